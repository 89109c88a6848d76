#!/usr/bin/env python3
"""Lateral ride and hunting stability of a high-speed car, served over
railopt-job/2 (one job a line on stdin, one result a line on stdout;
standard library only).

A stand-in for a multibody model of your own, with the trade-off every
bogie designer meets: stiff primary longitudinal springs and strong yaw
dampers hold the wheelsets against hunting, and pass more of the track's
lateral irregularity into the car body.

Factors (by the names the study gives them):
  kpx_kn_per_m          primary longitudinal stiffness per axle box
  kpy_kn_per_m          primary lateral stiffness per axle box
  yaw_damper_kns_per_m  yaw damper per side
  ksy_kn_per_m          secondary lateral stiffness per air spring
  csy_kns_per_m         secondary lateral damper per bogie
  anti_roll_bar_knm_per_rad
  speed_kmh, conicity (wheel-rail equivalent conicity), track_quality
  (a factor on the irregularity's amplitude), car_body_mass_t

Outputs:
  critical_speed_kmh    linear critical (hunting) speed of the bogie,
                        shaped like the classical result for a bogie held
                        by longitudinal springs and yaw dampers: it grows
                        with the square root of the primary longitudinal
                        stiffness, with the yaw damping and weakly with the
                        lateral stiffness, and falls as the inverse square
                        root of the conicity; the body's mass lowers it a
                        little through the secondary coupling. 420 km/h at
                        12 MN/m, 250 kN s/m and a conicity of 0.15.
  wy                    lateral Sperling index at the car body's floor,
                        from one dominant response at the bogie's
                        kinematic frequency (Klingel's wavelength of a
                        wheelset, lengthened by the wheelbase): the floor
                        acceleration grows with speed, with the
                        stiffnesses that pass the bogie's motion up, and
                        with the track's amplitude as q (so W as q^0.3);
                        the secondary damper has an optimum, the body's
                        mass calms it.

These are closed forms with the right trends, not a validated model: they
show how a study asks a model of its own about its own factors.
"""

import json
import math
import sys

R0 = 0.43      # wheel rolling radius (m)
B = 0.7465     # half the contact-point distance (m)
L = 1.25       # half the bogie's wheelbase (m)


def critical_speed(f):
    kpx = f["kpx_kn_per_m"] / 12000.0
    kpy = f["kpy_kn_per_m"] / 6000.0
    yaw = f["yaw_damper_kns_per_m"] / 250.0
    conicity = f["conicity"] / 0.15
    mass = f["car_body_mass_t"] / 32.5
    return 420.0 * kpx ** 0.5 * yaw ** 0.3 * kpy ** 0.05 / conicity ** 0.5 / mass ** 0.1


def wy(f):
    speed = f["speed_kmh"] / 3.6
    wavelength = 2.0 * math.pi * math.sqrt(R0 * B / f["conicity"]) * math.sqrt(1.0 + (L / B) ** 2)
    klingel = speed / wavelength
    # Weighting of Sperling's lateral index around the kinematic frequency.
    weight = 0.737 * math.sqrt((1.911 * klingel ** 2 + (0.25 * klingel ** 2) ** 2)
                               / ((1 - 0.277 * klingel ** 2) ** 2 + (1.563 * klingel - 0.0368 * klingel ** 3) ** 2))
    transmitted = (
        (f["kpx_kn_per_m"] / 12000.0) ** 0.25
        * (f["kpy_kn_per_m"] / 6000.0) ** 0.15
        * (f["yaw_damper_kns_per_m"] / 250.0) ** 0.2
        * (f["ksy_kn_per_m"] / 180.0) ** 0.4
        * (1.0 + 0.5 * math.log(f["csy_kns_per_m"] / 30.0) ** 2)
        * (f["anti_roll_bar_knm_per_rad"] / 2500.0) ** 0.05
        / (f["car_body_mass_t"] / 32.5) ** 0.5
    )
    acceleration = 2.5 * f["track_quality"] * (speed / 83.3) ** 1.5 * transmitted  # m/s^2
    return 0.896 * (acceleration ** 3 * weight / klingel) ** 0.1 * 10.0 ** 0.3


for line in sys.stdin:
    if line.strip():
        job = json.loads(line)
        factors = job["factors"]
        result = {
            "job_id": job["job_id"],
            "wy": wy(factors),
            "critical_speed_kmh": critical_speed(factors),
        }
        print(json.dumps(result), flush=True)
