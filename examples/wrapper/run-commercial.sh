#!/bin/sh
# Template: a commercial multibody code (SIMPACK, VAMPIRE, GENSYS, Universal
# Mechanism, ...) as railopt's external model, one process per job
# (`mode = "per-job"`). railopt writes one job (railopt-job/1, see
# ../../docs/job-protocol.md) to stdin and reads one result from stdout.
#
# The three steps below are what to adapt: write the code's input file from
# the job, run the code in batch mode, parse its output. As shipped, the
# "code" is railopt's own model (`railopt simulate`, found through
# $RAILOPT_BIN or on PATH), so the template runs as it is.
#
# Anything written to stderr is kept by railopt; its last lines appear in
# the error if this job fails. Exit non-zero on failure.
set -eu

SOLVER=${RAILOPT_BIN:-railopt}

work=$(mktemp -d "${TMPDIR:-/tmp}/railopt-job.XXXXXX")
trap 'rm -rf "$work"' EXIT INT TERM
cat > "$work/job.json"

# 1. The code's input file from the job. A real wrapper fills its template
#    deck (spring and damper values, speed, load case, track file) here.
python3 - "$work/job.json" "$work/vehicle.inp" <<'PY'
import json, sys
job = json.load(open(sys.argv[1]))
s, c = job["suspension"], job["condition"]
with open(sys.argv[2], "w") as deck:
    deck.write(f"! railopt job {job['job_id']}\n")
    deck.write(f"PRIMARY_STIFFNESS   {s['kpz_kn_per_m'] * 1e3:.6g} N/m\n")
    deck.write(f"PRIMARY_DAMPING     {s['cpz_kns_per_m'] * 1e3:.6g} N s/m\n")
    deck.write(f"SECONDARY_STIFFNESS {s['ksz_kn_per_m'] * 1e3:.6g} N/m\n")
    deck.write(f"SECONDARY_DAMPING   {s['csz_kns_per_m'] * 1e3:.6g} N s/m\n")
    deck.write(f"SPEED               {c['speed_kmh'] / 3.6:.6g} m/s\n")
    deck.write(f"LOAD_FRACTION       {c['load_fraction']}\n")
    deck.write(f"CURVE_RADIUS        {c['radius_m'] or 0} m\n")
    deck.write(f"TRACK_SEED          {job['settings']['track']['seed']}\n")
PY

# 2. Run the code in batch mode; keep its log for the error message.
#    A real wrapper runs e.g. `simpack-slv --batch vehicle.spck` here.
if ! "$SOLVER" simulate --job "$work/job.json" > "$work/results.out" 2> "$work/solver.log"; then
    echo "solver failed; last lines of its log:" >&2
    tail -n 5 "$work/solver.log" >&2
    exit 1
fi

# 3. The result from the code's output: job id, W, and any further outputs.
python3 - "$work/job.json" "$work/results.out" <<'PY'
import json, sys
job = json.load(open(sys.argv[1]))
out = json.loads(open(sys.argv[2]).read())
result = {"job_id": job["job_id"], "w": out["w"]}
for name in ("w_front", "w_rear"):
    if name in out:
        result[name] = out[name]
print(json.dumps(result))
PY
