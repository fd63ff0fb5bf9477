#!/usr/bin/env python3
"""Independent recomputation of gearsim's sensitivity indices with SALib (and of its Sobol'
sequence with scipy).

Usage: crosscheck_salib.py DIR
       crosscheck_salib.py --dataset DATASET INDICES.json

DIR holds what crates/sensitivity/tests/salib.rs wrote: manifest.json, which lists the cases,
and little-endian f64 files of their sample matrices and outputs. For a `sobol` case SALib's
sobol.analyze runs on the same outputs (in the same Saltelli layout) and its S1, ST and S2 must
equal the Rust ones to 1e-10; for a `morris` case SALib's morris.analyze runs on the same
trajectories and outputs and mu, mu* and sigma must agree to 1e-10; for a `sequence` case the
unscrambled Sobol' points must equal scipy.stats.qmc.Sobol's (32 bits) exactly.

With --dataset, DATASET is a `sobol` or `morris` sweep dataset and INDICES.json what
`gearsim sensitivity DATASET --json` printed for it (crates/gearsim/tests/sweep_sensitivity.rs):
the case table is read with pyarrow, each output's blocks with a case not `ok` or a missing
value are dropped (the documented rule, applied here independently), SALib analyses the rest
(Morris: on the axis values themselves) and every index must agree to 1e-10, the counts of
blocks used and dropped exactly.

Each comparison is printed. Exit status: 0 all agree, 1 a mismatch, 3 SALib, scipy, numpy or
pyarrow not importable (the Rust tests then skip unless GEARSIM_REQUIRE_PY=1).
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


def check_count(label, rust, ref):
    global CHECKS
    CHECKS += 1
    ok = int(rust) == int(ref)
    print(f"{'ok ' if ok else 'BAD'} {label}: rust {rust} python {ref}")
    if not ok:
        FAILURES.append(label)


def dataset(path, indices_json):
    try:
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover
        print(f"skipped: pyarrow not installed ({exc})")
        sys.exit(3)
    res = json.loads(pathlib.Path(indices_json).read_text())
    design = res["design"]
    factors = design["factors"]
    axes = [a for f in factors for a in f["axes"]]
    spec = json.loads((pathlib.Path(path) / "_spec.json").read_text())
    order = [a["name"] for a in spec["spec"]["designs"][0]["axes"]]
    groups = [next(i for i, f in enumerate(factors) if a in f["axes"]) for a in order]
    k = len(factors)
    tab = pq.read_table(path).to_pydict()
    rows = res["cases"]["spec"]
    idx = np.array(tab["case_index"], dtype=np.int64)
    ok = np.array([s == "ok" for s in tab["status"]])
    case = {"d": len(order), "groups": groups}
    if design["kind"] == "sobol":
        per = 2 * k + 2 if design["second_order"] else k + 2
    else:
        per = k + 1
        x = np.full((rows, len(order)), np.nan)
        for j, a in enumerate(order):
            x[idx, j] = np.array(tab[a], dtype=float)
    for out in res["outputs"]:
        name = out["name"]
        y = np.full(rows, np.nan)
        vals = np.array([np.nan if v is None else v for v in tab[name]], dtype=float)
        y[idx[ok]] = vals[ok]
        blocks = y.reshape(-1, per)
        keep = np.all(np.isfinite(blocks), axis=1)
        used, dropped = int(keep.sum()), int((~keep).sum())
        if design["kind"] == "sobol":
            check_count(f"{name} points used", out["points_used"], used)
            check_count(f"{name} points dropped", out["points_dropped"], dropped)
            if used < 2 or out["constant"]:
                continue
            yk = blocks[keep].reshape(-1)
            s = salib_sobol.analyze(
                problem(case), yk, calc_second_order=design["second_order"], num_resamples=10, seed=1
            )
            for g in range(k):
                check(f"{name} S1[{g}]", out["S1"][g]["value"], s["S1"][g])
                check(f"{name} ST[{g}]", out["ST"][g]["value"], s["ST"][g])
            for e in out["S2"]:
                g, h = (next(i for i, f in enumerate(factors) if f["name"] == n) for n in e["factors"])
                check(f"{name} S2[{g},{h}]", e["value"], s["S2"][g][h])
        else:
            check_count(f"{name} trajectories used", out["trajectories_used"], used)
            check_count(f"{name} trajectories dropped", out["trajectories_dropped"], dropped)
            if used < 2:
                continue
            xk = x.reshape(-1, per, len(order))[keep].reshape(-1, len(order))
            yk = blocks[keep].reshape(-1)
            s = salib_morris.analyze(
                problem(case), xk, yk, num_levels=design["levels"], num_resamples=10, seed=1
            )
            for g in range(k):
                f = out["factors"][g]
                check(f"{name} mu*[{g}]", f["value"], s["mu_star"][g])
                check(f"{name} mu[{g}]", f["mu"], s["mu"][g])
                check(f"{name} sigma[{g}]", f["sigma"], s["sigma"][g])


def main():
    if sys.argv[1] == "--dataset":
        dataset(sys.argv[2], sys.argv[3])
        print(f"{CHECKS - len(FAILURES)} passed, {len(FAILURES)} failed")
        sys.exit(1 if FAILURES else 0)
    d = pathlib.Path(sys.argv[1])
    manifest = json.loads((d / "manifest.json").read_text())
    for case in manifest["cases"]:
        {"sobol": sobol_case, "morris": morris_case, "sequence": sequence_case}[case["kind"]](d, case)
    print(f"{CHECKS - len(FAILURES)} passed, {len(FAILURES)} failed")
    sys.exit(1 if FAILURES else 0)


if __name__ == "__main__":
    main()
