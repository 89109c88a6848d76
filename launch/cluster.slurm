#!/bin/bash
# A study over several nodes of a Slurm allocation: the study (planner,
# fitter, analyzer and local workers) on the first node, `railopt host`
# with its own workers on every other one. Hosts join over Zenoh: TCP for
# the cluster's own network, or mutually authenticated TLS when
# RAILOPT_TLS_DIR names a folder (the certificates are made there with
# `railopt tls-init` on the first run, naming the first node; keep it on
# the shared file system, or copy ca.pem, host.pem and host.key to every
# node). Nothing but railopt runs on any node.
#
# Hosts in another subnet than the study (no route to its address) can
# meet it through a Zenoh router of the same Zenoh version (1.10.2) on a
# gateway both sides reach: `zenohd -e tcp/STUDY:7447 -l tcp/0.0.0.0:7447`
# connects the router to the study's endpoint, and the hosts connect to
# the router (`--connect tcp/GATEWAY:7447`). A host is a Zenoh client,
# which a router always forwards for. `tests/cluster.rs` runs a host
# through such a router (the router in the test's process, configured as
# that command line configures zenohd); `railopt study` itself has no
# option to connect to a router. See the README's "Hosts of a cluster".
#
#   sbatch --nodes=4 launch/cluster.slurm [--config study.toml]
#   RAILOPT_TLS_DIR=$PWD/tls sbatch --nodes=4 launch/cluster.slurm [--config study.toml]
#
# The output folder must be on a file system the nodes share (the hosts
# read the token the study writes there); with an external model in the
# config, its command must exist on every node under the same path.
#SBATCH --job-name=railopt-study
#SBATCH --exclusive
#SBATCH --ntasks-per-node=1
set -eu

bin=${RAILOPT_BIN:-$SLURM_SUBMIT_DIR/target/release/railopt}
out=${RAILOPT_OUT:-$SLURM_SUBMIT_DIR/study-out-$SLURM_JOB_ID}
port=${RAILOPT_PORT:-7447}
nodes=$(scontrol show hostnames "$SLURM_JOB_NODELIST")
first=$(echo "$nodes" | head -n 1)
tls_dir=${RAILOPT_TLS_DIR:-}
if [ -n "$tls_dir" ]; then
    # The hosts check that the study's certificate names the node they
    # connect to: a set made for another first node is refused by them
    # (name every node a study may start on with `tls-init --study-host
    # a,b,…` to keep one set for all allocations).
    if [ ! -e "$tls_dir/ca.pem" ]; then
        "$bin" tls-init "$tls_dir" --study-host "$first"
    fi
    scheme=tls
    tls=(--tls-dir "$tls_dir")
else
    scheme=tcp
    tls=()
fi
endpoint="$scheme/$first:$port"

mkdir -p "$out"
# The study on the first node: it listens for hosts and writes the token
# (readable by its owner only) to $out/host-token.
srun --nodes=1 --ntasks=1 --nodelist="$first" \
    "$bin" study --listen "$scheme/0.0.0.0:$port" "${tls[@]}" --out "$out" "$@" &
study=$!

# Wait for the token, then start one host on every other node. A host
# that starts before the study listens keeps trying for --wait-s; hosts
# may also join later or leave (their jobs are re-queued).
while [ ! -s "$out/host-token" ]; do
    kill -0 "$study" 2>/dev/null || { wait "$study"; exit $?; }
    sleep 1
done
others=$(echo "$nodes" | tail -n +2 | paste -sd, -)
if [ -n "$others" ]; then
    srun --nodes="$(echo "$nodes" | tail -n +2 | wc -l)" --ntasks-per-node=1 --nodelist="$others" \
        "$bin" host --connect "$endpoint" "${tls[@]}" --token-file "$out/host-token" &
fi

# The study's exit status is the job's; the hosts exit 0 when it completes.
status=0
wait "$study" || status=$?
wait || true
exit $status
