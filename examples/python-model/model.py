#!/usr/bin/env python3
"""A small external vehicle model for railopt, in plain Python.

It speaks railopt's job protocol, railopt-job/1 (see ../../docs/job-protocol.md):
every line on stdin is one job, every line on stdout is its result. Run as
`python3 model.py` it serves jobs until stdin ends, so the same script works
in both of railopt's modes ("persistent": one process for many jobs;
"per-job": one process for one job).

The model is a two-mass bounce model, half a car: a car-body mass on the
air springs (Ksz, Csz) over a bogie mass on the primary suspension (Kpz,
Cpz), excited by a vertical track irregularity of the German spectrum
shape. Its vertical Sperling index is computed from the body acceleration
spectrum with the weighting of GB 5599. It is a stand-in for a user's own
model, not a replacement for railopt's built-in one: it ignores pitch,
wheelbase filtering and the second bogie.

Standard library only.
"""

import json
import math
import sys

PROTOCOL = "railopt-job/1"


def sperling_weighting(f):
    """GB 5599 vertical weighting F(f) of the Sperling index."""
    if f < 5.9:
        return 0.325 * f * f
    if f < 20.0:
        return 400.0 / (f * f)
    return 1.0


def track_psd(omega, speed_m_s):
    """German high-interference vertical profile PSD, as a function of the
    temporal frequency omega (rad/s) at speed v: S_t(omega) = S(Omega)/v."""
    a_v = 1.080e-7  # m rad
    omega_c = 0.8246  # rad/m
    omega_r = 0.0206  # rad/m
    big_omega = omega / speed_m_s
    s = (a_v * omega_c**2) / ((big_omega**2 + omega_r**2) * (big_omega**2 + omega_c**2))
    return s / speed_m_s


def ride_index(job):
    s = job["suspension"]
    c = job["condition"]
    v = job["vehicle"]
    # Half a car body per bogie, with the passengers.
    passengers = c["load_fraction"] * v["passenger_capacity"] * v["mass_per_passenger_kg"]
    m_body = (v["car_body_mass_t"] * 1000.0 + passengers) / 2.0
    m_bogie = v["bogie_mass_t"] * 1000.0
    # Two air springs and dampers per bogie, four axle boxes.
    k_s = 2.0 * s["ksz_kn_per_m"] * 1000.0
    c_s = 2.0 * s["csz_kns_per_m"] * 1000.0
    k_p = 4.0 * s["kpz_kn_per_m"] * 1000.0
    c_p = 4.0 * s["cpz_kns_per_m"] * 1000.0
    speed = c["speed_kmh"] / 3.6

    ride = job["settings"]["ride"]
    f_lo, f_hi = ride["min_frequency_hz"], ride["max_frequency_hz"]
    steps = 400
    df = (f_hi - f_lo) / steps
    weighted = 0.0  # sum of a^3 F(f) / f, a in cm/s^2
    variance = 0.0  # of the body acceleration, (m/s^2)^2
    for i in range(steps):
        f = f_lo + (i + 0.5) * df
        w = 2.0 * math.pi * f
        # (K - w^2 M + i w C) q = [0, k_p + i w c_p] z for the two masses.
        a11 = complex(k_s - w * w * m_body, w * c_s)
        a12 = complex(-k_s, -w * c_s)
        a22 = complex(k_s + k_p - w * w * m_bogie, w * (c_s + c_p))
        rhs = complex(k_p, w * c_p)
        body = -a12 * rhs / (a11 * a22 - a12 * a12)
        # One-sided acceleration PSD per Hz, and the amplitude of the
        # spectral line that carries this band's variance.
        psd = abs(body) ** 2 * w**4 * track_psd(w, speed) * 2.0 * math.pi
        variance += psd * df
        amplitude_cm_s2 = 100.0 * math.sqrt(2.0 * psd * df)
        weighted += amplitude_cm_s2**3 * sperling_weighting(f) / f
    return 0.896 * weighted**0.1, math.sqrt(variance)


def serve(stream):
    for line in stream:
        if not line.strip():
            continue
        job = json.loads(line)
        if job.get("protocol") != PROTOCOL:
            print(f"unknown protocol {job.get('protocol')!r}", file=sys.stderr)
            sys.exit(2)
        w, rms = ride_index(job)
        # `w` is required; further numeric outputs are kept by the study.
        print(json.dumps({"job_id": job["job_id"], "w": w, "rms_body_m_s2": rms}), flush=True)


if __name__ == "__main__":
    serve(sys.stdin)
