#!/usr/bin/env bash
# Measures what docs/performance.md's table lists and writes the table
# again, with the date and the machine in it: release build, the benches of
# the workspace, criterion's medians.
#
#     scripts/performance.sh            # about 20 minutes on 2 cores
#
# Run it on an otherwise idle machine; the table says what each figure is
# and which bench made it. Everything outside the table's markers in
# docs/performance.md is left as it is.
set -euo pipefail
cd "$(dirname "$0")/.."

logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT

cargo build --release -p railopt
cargo bench -p railopt-tests --bench default_study | tee "$logs/default_study.txt"
cargo bench -p railopt-simulator --bench simulate -- --noplot \
    '^(freq_rigid|time_rigid|curve_hybrid_rigid|freq_rigid_new_track)$'
for bench in freq_rigid time_rigid curve_hybrid_rigid freq_rigid_new_track; do
    cp "target/criterion/$bench/new/estimates.json" "$logs/$bench.json"
done
cargo bench -p railopt-tests --bench job_stream | tee "$logs/job_stream.txt"
cargo bench -p railopt-tests --bench node_set | tee "$logs/node_set.txt"
cargo bench -p railopt-tests --bench ten_factors | tee "$logs/ten_factors.txt"

machine="$(nproc) cores ($(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)), $(awk '/^MemTotal/ { printf "%.0f GiB", $2 / 1048576 }' /proc/meminfo)"
python3 scripts/performance_table.py "$logs" "$(date -u +%F)" "$machine" docs/performance.md
echo "docs/performance.md: table written"
