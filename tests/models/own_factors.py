#!/usr/bin/env python3
"""A model of factors of its own, served over railopt-job/2: a lateral
ride index `wy` as a closed form of a primary longitudinal stiffness, a
yaw damper, the wheel-rail conicity and the speed. It reports no `w`, and
it reports the protocol version it was started for.

tests/external.rs computes the same formula from each journaled job's
factors and checks it against the journaled `wy`.
"""

import json
import math
import os
import sys

VERSION = 2.0 if os.environ.get("RAILOPT_JOB_PROTOCOL") == "railopt-job/2" else 0.0


def wy(factors):
    kpx = factors["kpx_kn_per_m"] / 10000.0
    yaw = factors["yaw_damper_kns_per_m"] / 250.0
    conicity = factors["conicity"]
    speed = factors["speed_kmh"] / 300.0
    return (1.0 + conicity * speed * speed) * math.exp((kpx - 1.1) ** 2 + (yaw - 0.9) ** 2)


for line in sys.stdin:
    if line.strip():
        job = json.loads(line)
        assert job["protocol"] == "railopt-job/2", job["protocol"]
        result = {"job_id": job["job_id"], "wy": wy(job["factors"]), "protocol_version": VERSION}
        print(json.dumps(result), flush=True)
