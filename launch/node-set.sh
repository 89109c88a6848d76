#!/bin/sh
# Starts a study's node set as separate background processes, one per node:
# the planner, the fitter, the analyzer and N simulator workers. Every node
# starts from the study id and the study config alone (see
# `railopt node <role> --help`), in any order; each writes its own log file
# OUT/logs/<node>.log. The script waits for all of them and exits non-zero
# if any node failed; one Ctrl-C (or SIGTERM) stops them all, and the
# journal OUT/runs.jsonl lets `railopt study --resume OUT` finish the study.
#
# Usage: launch/node-set.sh [N] [--config FILE] [--out DIR] [--study ID]
#   N        simulator workers (default: the number of cores)
#   --config the study config (default: the embedded default study)
#   --out    output folder (default: study-out)
#   --study  study id (default: a new one); more workers can join with
#            `railopt node worker --study ID` or launch/add-worker.sh ID
# At the end `railopt clean --study ID` removes the study's shared memory.
#
# To run the node set under systemd or a cluster scheduler instead, turn
# each `start` line below into one unit or task with the same command line:
# e.g. a railopt-planner@.service with
#   ExecStart=/usr/local/bin/railopt node planner --study %i --config /etc/railopt/study.toml --out /var/lib/railopt/%i
# and likewise for fitter, analyzer and a templated worker unit; under Slurm,
# one `srun` step per line on the same host (the nodes share memory).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
bin=${RAILOPT_BIN:-$here/../target/release/railopt}

workers=$(nproc)
case "${1:-}" in
    ''|-*) ;;
    *) workers=$1; shift ;;
esac
config=
out=study-out
study=$(date +%s)-$$
while [ $# -gt 0 ]; do
    case "$1" in
        --config) config=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --study) study=$2; shift 2 ;;
        *) echo "usage: $0 [N] [--config FILE] [--out DIR] [--study ID]" >&2; exit 2 ;;
    esac
done

mkdir -p "$out/logs"
set -- --study "$study" --out "$out"
if [ -n "$config" ]; then
    set -- "$@" --config "$config"
fi

pids=
start() { # start NAME ROLE ARGS...: one node in the background, its log in OUT/logs
    name=$1
    role=$2
    shift 2
    "$bin" node "$role" "$@" >"$out/logs/$name.log" 2>&1 &
    pids="$pids $!"
}
stop() {
    trap '' INT TERM
    echo "node-set: stopping study $study" >&2
    for pid in $pids; do kill -TERM "$pid" 2>/dev/null || true; done
}
trap stop INT TERM

echo "study $study"
# The order does not matter: a node started before its peers waits for them.
start planner planner "$@"
start fitter fitter "$@"
start analyzer analyzer "$@"
k=0
while [ "$k" -lt "$workers" ]; do
    start "worker-$k" worker "$@"
    k=$((k + 1))
done

failed=0
for pid in $pids; do
    rc=0
    wait "$pid" || rc=$?
    # A signal interrupts `wait` (status > 128); the node is still stopping.
    while [ "$rc" -gt 128 ] && kill -0 "$pid" 2>/dev/null; do
        rc=0
        wait "$pid" || rc=$?
    done
    [ "$rc" -eq 0 ] || failed=1
done
# iceoryx2 keeps the domain's management files after the last node exits.
"$bin" clean --study "$study" 2>/dev/null || true
if [ "$failed" -ne 0 ]; then
    echo "node-set: study $study failed; see $out/logs/" >&2
    exit 1
fi
echo "node-set: study $study finished; output in $out" >&2
