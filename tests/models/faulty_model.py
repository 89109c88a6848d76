#!/usr/bin/env python3
"""A test model that speaks railopt-job/1 like examples/python-model/model.py
and misbehaves on request, one way per option:

  --fail-on ID      exit with status 3 (after a line on stderr) on job ID
  --hang-on ID      never answer job ID
  --garbage-on ID   answer job ID with a line that is not JSON
  --nan-on ID       answer job ID with w = NaN
  --wrong-id-on ID  answer job ID with the id of another job
  --silent-on ID    exit 0 on job ID without answering
  --bare-on ID      answer job ID with w alone, without rms_body_m_s2
  --die-after N     exit (status 0, mid-stream) instead of answering the job
                    after N answered by this process
  --while-exists F  misbehave only while file F exists (the "fix" is to
                    remove it)
  --once            remove F after misbehaving once (a fault that passes)
  --started-dir D   write D/<job id>.<pid> when a job starts (tests see
                    which processes run)
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "examples", "python-model"))
import model  # noqa: E402

parser = argparse.ArgumentParser()
for name in ["fail-on", "hang-on", "garbage-on", "nan-on", "wrong-id-on", "silent-on", "bare-on",
             "die-after"]:
    parser.add_argument("--" + name, type=int)
parser.add_argument("--while-exists")
parser.add_argument("--once", action="store_true")
parser.add_argument("--started-dir")
args = parser.parse_args()


def broken():
    return args.while_exists is None or os.path.exists(args.while_exists)


answered = 0
for line in sys.stdin:
    if not line.strip():
        continue
    job = json.loads(line)
    job_id = job["job_id"]
    if args.started_dir:
        open(os.path.join(args.started_dir, f"{job_id}.{os.getpid()}"), "w").close()
    print(f"faulty model: job {job_id}", file=sys.stderr, flush=True)
    if broken():
        if job_id == args.fail_on:
            print(f"faulty model: solver diverged on job {job_id}", file=sys.stderr, flush=True)
            sys.exit(3)
        if job_id == args.hang_on:
            time.sleep(3600)
        if job_id == args.garbage_on:
            print("Licence server not reachable, retrying", flush=True)
            continue
        if job_id == args.nan_on:
            print(json.dumps({"job_id": job_id, "w": float("nan")}), flush=True)
            continue
        if job_id == args.wrong_id_on:
            print(json.dumps({"job_id": job_id + 1000, "w": 2.5}), flush=True)
            continue
        if job_id == args.silent_on:
            sys.exit(0)
        if job_id == args.bare_on:
            w, _ = model.ride_index(job)
            print(json.dumps({"job_id": job_id, "w": w}), flush=True)
            if args.once and args.while_exists:
                os.remove(args.while_exists)
            continue
        if args.die_after is not None and answered == args.die_after:
            sys.exit(0)
    w, rms = model.ride_index(job)
    print(json.dumps({"job_id": job_id, "w": w, "rms_body_m_s2": rms}), flush=True)
    answered += 1
