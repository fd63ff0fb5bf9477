#!/usr/bin/env python3
"""Measures the two figures docs/python.md quotes (timings, so measured here, not asserted in
the tests):

1. the call overhead of ``gearsim.simulate`` for a 0.1 s case: the wall time of the Python
   call less the time the case took in Rust (``Case.case_wall_s``: validation, simulation,
   features), so the overhead is what the binding adds (building the config from the preset
   and overrides, the worker thread, the result's dicts and numpy views);
2. ``simulate_many`` on 2 threads against 1: the same 16 cases, alternating rounds.

    python3 python/bench/measure.py [--rounds N]

On a shared machine, run it when it is quiet, and read the spread, not only the median.
"""

import argparse
import statistics
import time

import gearsim


def overhead(preset, rounds):
    rows = []
    case = None
    for _ in range(rounds):
        del case  # the last case's buffers are freed outside the timing (as a loop in Rust would)
        started = time.perf_counter()
        case = gearsim.simulate(preset=preset, t_end=0.1, warn=False)
        wall = time.perf_counter() - started
        rows.append((wall - case.case_wall_s, case.case_wall_s))
    over = [r[0] for r in rows]
    inner = [r[1] for r in rows]
    share = [o / i for o, i in rows]
    print(
        f"{preset}, 0.1 s case ({case.steps} steps, {len(case.signals)} signals, {len(case.features)} features): "
        f"case in Rust median {statistics.median(inner) * 1e3:.2f} ms (min {min(inner) * 1e3:.2f}); "
        f"call overhead median {statistics.median(over) * 1e3:.3f} ms (min {min(over) * 1e3:.3f}, max {max(over) * 1e3:.3f}) "
        f"= {100 * statistics.median(share):.2f} % of the case (min {100 * min(share):.2f} %, max {100 * max(share):.2f} %)"
    )


def speedup(rounds, cases, t_end):
    configs = [
        gearsim.preset("paper").set("defects.0.size", 0.05 * i).set("sim.t_end_s", t_end).set("sim.steady_start_s", t_end / 2)
        for i in range(cases)
    ]
    ratios, t1s, t2s = [], [], []
    for _ in range(rounds):
        times = {}
        for threads in (1, 2):
            started = time.perf_counter()
            gearsim.simulate_many(configs, threads=threads, warn=False)
            times[threads] = time.perf_counter() - started
        t1s.append(times[1])
        t2s.append(times[2])
        ratios.append(times[1] / times[2])
    print(
        f"simulate_many, {cases} paper cases of {t_end} s: 1 thread median {statistics.median(t1s):.3f} s, "
        f"2 threads {statistics.median(t2s):.3f} s; speed-up per round median {statistics.median(ratios):.2f}x "
        f"(min {min(ratios):.2f}x, max {max(ratios):.2f}x; by the fastest runs {min(t1s) / min(t2s):.2f}x)"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    gearsim.simulate(t_end=0.05, warn=False)  # warm-up: page faults, lazy initialisation
    for preset in ("paper", "rig"):
        overhead(preset, 5 * args.rounds)
    speedup(args.rounds, cases=16, t_end=0.5)


if __name__ == "__main__":
    main()
