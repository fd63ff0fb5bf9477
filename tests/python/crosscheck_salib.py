#!/usr/bin/env python3
"""Independent recomputation of gearsim's sensitivity indices with SALib (and of its Sobol'
sequence with scipy).

Usage: crosscheck_salib.py DIR

DIR holds what crates/sensitivity/tests/salib.rs wrote: manifest.json, which lists the cases,
and little-endian f64 files of their sample matrices and outputs. For a `sobol` case SALib's
sobol.analyze runs on the same outputs (in the same Saltelli layout) and its S1, ST and S2 must
equal the Rust ones to 1e-10; for a `morris` case SALib's morris.analyze runs on the same
trajectories and outputs and mu, mu* and sigma must agree to 1e-10; for a `sequence` case the
unscrambled Sobol' points must equal scipy.stats.qmc.Sobol's (32 bits) exactly. Each
comparison is printed. Exit status: 0 all agree, 1 a mismatch, 3 SALib, scipy or numpy not
importable (the Rust test then skips unless GEARSIM_REQUIRE_PY=1).
"""

import json
import math
import pathlib
import sys

try:
    import numpy as np
    from scipy.stats import qmc
    from SALib.analyze import morris as salib_morris
    from SALib.analyze import sobol as salib_sobol
except ImportError as exc:  # pragma: no cover - exercised only without the packages
    print(f"skipped: SALib/scipy/numpy not installed ({exc})")
    sys.exit(3)

TOL = 1e-10
FAILURES = []
CHECKS = 0


def check(label, rust, ref):
    """Compares two numbers to TOL (absolute); None (NaN in Rust) equals NaN."""
    global CHECKS
    CHECKS += 1
    ref = float(ref)
    if rust is None or math.isnan(ref):
        ok = rust is None and math.isnan(ref)
        err = 0.0 if ok else math.inf
    else:
        err = abs(float(rust) - ref)
        ok = err <= TOL
    print(f"{'ok ' if ok else 'BAD'} {label}: rust {rust} salib {ref} (|diff| {err:.1e})")
    if not ok:
        FAILURES.append(label)


def load(d, name, shape):
    return np.fromfile(d / name, dtype="<f8").reshape(shape)


def problem(case):
    d = case["d"]
    p = {"num_vars": d, "names": [f"x{i}" for i in range(d)], "bounds": [[0.0, 1.0]] * d}
    if len(set(case["groups"])) < d:
        p["groups"] = [f"g{g}" for g in case["groups"]]
    return p


def sobol_case(d, case):
    k = len(set(case["groups"]))
    per = 2 * k + 2 if case["second_order"] else k + 2
    y = load(d, case["y"], (case["n"] * per,))
    s = salib_sobol.analyze(
        problem(case), y, calc_second_order=case["second_order"], num_resamples=10, seed=1
    )
    rust = case["rust"]
    for g in range(k):
        check(f"{case['name']} S1[{g}]", rust["S1"][g], s["S1"][g])
        check(f"{case['name']} ST[{g}]", rust["ST"][g], s["ST"][g])
    for g, h, v in rust.get("S2", []):
        check(f"{case['name']} S2[{g},{h}]", v, s["S2"][g][h])


def morris_case(d, case):
    k = len(set(case["groups"]))
    rows = case["r"] * (k + 1)
    x = load(d, case["x"], (rows, case["d"]))
    y = load(d, case["y"], (rows,))
    s = salib_morris.analyze(problem(case), x, y, num_levels=case["levels"], num_resamples=10, seed=1)
    rust = case["rust"]
    for g in range(k):
        check(f"{case['name']} mu*[{g}]", rust["mu_star"][g], s["mu_star"][g])
        check(f"{case['name']} mu[{g}]", rust["mu"][g], s["mu"][g])
        check(f"{case['name']} sigma[{g}]", rust["sigma"][g], s["sigma"][g])


def sequence_case(d, case):
    global CHECKS
    x = load(d, case["x"], (case["n"], case["d"]))
    ref = qmc.Sobol(d=case["d"], scramble=False, bits=32).random(case["n"])
    CHECKS += 1
    same = np.array_equal(x, ref)
    diff = int(np.sum(x != ref))
    print(f"{'ok ' if same else 'BAD'} {case['name']}: {case['n']} x {case['d']} points, {diff} differ")
    if not same:
        FAILURES.append(case["name"])


def main():
    d = pathlib.Path(sys.argv[1])
    manifest = json.loads((d / "manifest.json").read_text())
    for case in manifest["cases"]:
        {"sobol": sobol_case, "morris": morris_case, "sequence": sequence_case}[case["kind"]](d, case)
    print(f"{CHECKS - len(FAILURES)} passed, {len(FAILURES)} failed")
    sys.exit(1 if FAILURES else 0)


if __name__ == "__main__":
    main()
