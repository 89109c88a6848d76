#!/bin/sh
# Runs the default study (or $RAILOPT_CONFIG) with N workers (default: all cores).
# Usage: launch/study.sh [N] [extra `railopt study` arguments...]
set -eu
here=$(cd "$(dirname "$0")" && pwd)
bin=${RAILOPT_BIN:-$here/../target/release/railopt}
workers=${1:-$(nproc)}
[ $# -gt 0 ] && shift
if [ -n "${RAILOPT_CONFIG:-}" ]; then
    exec "$bin" study --workers "$workers" --config "$RAILOPT_CONFIG" "$@"
fi
exec "$bin" study --workers "$workers" "$@"
