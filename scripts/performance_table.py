#!/usr/bin/env python3
"""Writes docs/performance.md's table from what scripts/performance.sh
measured: `performance_table.py LOGS DATE MACHINE FILE`.

LOGS holds the benches' printed lines and criterion's estimates; the table
goes between the `<!-- measured -->` and `<!-- /measured -->` markers of
FILE, replacing what was there. A figure a bench did not print fails the
script instead of leaving a stale row.
"""

import json
import os
import re
import statistics
import sys


def text(logs, name):
    with open(os.path.join(logs, name), encoding="utf-8") as f:
        return f.read()


def match(pattern, source, what):
    found = re.search(pattern, source)
    if not found:
        sys.exit(f"performance_table: no {what} in the bench output")
    return found


def criterion_ms(logs, bench):
    with open(os.path.join(logs, f"{bench}.json"), encoding="utf-8") as f:
        return json.load(f)["median"]["point_estimate"] / 1e6


def rows(logs):
    study = text(logs, "default_study.txt")
    median = match(r"median ([\d.]+) s wall \(rounds ([\d.]+)–([\d.]+) s\)", study, "study median")
    parts = {}
    for name in ("simulation", "fit", "decision", "report"):
        values = [float(v) for v in re.findall(rf"{name} ([\d.]+) s", study)]
        if not values:
            sys.exit(f"performance_table: no {name} time in the default study's rounds")
        parts[name] = statistics.median(values)
    yield (
        "the default study (1499 simulations, 2 workers, release), `railopt study`",
        "`default_study`",
        f"**{median[1]} s** wall, rounds {median[2]}–{median[3]} s; "
        f"{parts['simulation']:.2f} s of simulation, fit {parts['fit']:.3f} s, "
        f"decision {parts['decision']:.3f} s, report {parts['report']:.3f} s",
        "≤ 3 s",
        float(median[1]) <= 3.0,
    )
    for bench, what, target in (
        ("freq_rigid", "one straight run, frequency solver, rigid body", 0.8),
        ("time_rigid", "one straight run, time solver, rigid body", 3.0),
        ("curve_hybrid_rigid", "one run in a curve (R 7000 m), hybrid solver", None),
        ("freq_rigid_new_track", "one straight run on a track of its own", None),
    ):
        ms = criterion_ms(logs, bench)
        yield (
            f"{what}, 300 km/h",
            f"`simulate/{bench}`",
            f"**{ms:.3f} ms** (criterion median)",
            f"≤ {target} ms" if target else "–",
            None if target is None else ms <= target,
        )
    stream = text(logs, "job_stream.txt")
    job = match(r"median ([\d.]+) ms a job \(rounds ([\d.]+)–([\d.]+)\)", stream, "job stream")
    yield (
        "a job of the built-in model served as an external one (`railopt simulate --job -`, 2000 jobs)",
        "`job_stream`",
        f"**{job[1]} ms** a job, rounds {job[2]}–{job[3]} ms",
        "≤ 1.5 ms",
        float(job[1]) <= 1.5,
    )
    nodes = text(logs, "node_set.txt")
    for workers in (1, 2):
        steady = match(
            rf"messaging, \d+ no-op jobs, {workers} worker\(s\): median steady state ([\d.]+) us/job",
            nodes,
            f"messaging with {workers} worker(s)",
        )
        yield (
            f"messaging per job (request, job, result, wake-ups), {workers} worker(s), steady state",
            "`node_set`",
            f"**{steady[1]} µs**",
            "≤ 50 µs",
            float(steady[1]) <= 50.0,
        )
    ten = text(logs, "ten_factors.txt")
    median = match(r"ten-factor study: median ([\d.]+) s \(rounds ([\d.]+)–([\d.]+) s\)", ten, "ten-factor median")
    yield (
        "fit, decision and report of a study of 10 factors with 100 training points (in process)",
        "`ten_factors`",
        f"**{median[1]} s**, rounds {median[2]}–{median[3]} s",
        "< 1 s",
        float(median[1]) < 1.0,
    )
    scaling = match(r"scaling: 1 -> 2 workers ([\d.]+)x", nodes, "scaling")
    yield (
        "time-domain simulations, 1 → 2 workers (median wall times)",
        "`node_set`",
        f"**{scaling[1]}×**",
        "≥ 1.8×",
        float(scaling[1]) >= 1.8,
    )


def table(logs, date, machine):
    lines = [
        f"Measured {date} on {machine}.",
        "",
        "| what | bench | figure | target | met | date | machine |",
        "|---|---|---|---|---|---|---|",
    ]
    for what, bench, figure, target, met in rows(logs):
        verdict = "–" if met is None else ("yes" if met else "**no**")
        lines.append(f"| {what} | {bench} | {figure} | {target} | {verdict} | {date} | {machine} |")
    return "\n".join(lines)


def main():
    logs, date, machine, path = sys.argv[1:5]
    with open(path, encoding="utf-8") as f:
        doc = f.read()
    begin, end = "<!-- measured -->", "<!-- /measured -->"
    if begin not in doc or end not in doc:
        sys.exit(f"performance_table: {path} lacks the {begin} … {end} markers")
    head, rest = doc.split(begin, 1)
    _, tail = rest.split(end, 1)
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"{head}{begin}\n{table(logs, date, machine)}\n{end}{tail}")


if __name__ == "__main__":
    main()
