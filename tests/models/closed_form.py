#!/usr/bin/env python3
"""A model whose robust optimum is known: W is a closed form of the
suspension and the running condition, served over railopt-job/1 (one job a
line on stdin, one result a line on stdout).

    W = noise(speed, load, radius) * exp(bowls(Kpz) + bowls(Cpz) + ...)

Each bowl's bottom sits on a level of the default study's robust design,
and noise multiplies every suspension alike, so the S/N ratio (smaller is
better) of an inner run is a constant minus a sum over the factors: the
main effects are additive and their optimum is the bowls' bottoms. tests/closed_form.rs computes the same formula in Rust
(`closed_form_w`) and the optimum straight from the crossed design.
"""

import json
import math
import sys


def w(job):
    s = job["suspension"]
    c = job["condition"]
    radius = c["radius_m"]
    curve = 0.0 if radius is None else (9000.0 - radius) / 3000.0
    noise = 1.0 + 0.5 * ((c["speed_kmh"] - 180.0) / 120.0) ** 2 + 0.4 * c["load_fraction"] + 0.3 * curve
    bowls = (
        ((s["kpz_kn_per_m"] - 1100.0) / 600.0) ** 2
        + ((s["cpz_kns_per_m"] - 22.5) / 10.0) ** 2
        + ((s["ksz_kn_per_m"] - 138.6) / 62.0) ** 2
        + ((s["csz_kns_per_m"] - 46.0) / 18.0) ** 2
    )
    return noise * math.exp(bowls)


for line in sys.stdin:
    if line.strip():
        job = json.loads(line)
        print(json.dumps({"job_id": job["job_id"], "w": w(job)}), flush=True)
