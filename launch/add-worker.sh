#!/bin/sh
# Adds one simulator worker to the running study ID.
# Usage: launch/add-worker.sh ID
set -eu
if [ $# -ne 1 ]; then
    echo "usage: $0 STUDY_ID" >&2
    exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
bin=${RAILOPT_BIN:-$here/../target/release/railopt}
exec "$bin" worker --study "$1"
