#!/usr/bin/env python3
"""Fault detection on unseen units, with and without each unit's healthy history.

    python3 examples/baseline_auc.py DIR [--trees 300] [--json OUT]

DIR is a dataset made with a `[baseline]` table (for example `sweeps/rig-baseline-units.toml`),
so `DIR.baseline/cases.parquet` holds every case row with its baseline columns. For each
feature set, a random forest is trained to tell healthy from faulty (any severity) on all units
but one and scores the held-out unit (leave-one-unit-out, grouped by `scatter_seed`: no unit,
and so no simulation, is on both sides). Printed per set: the AUC of healthy against each
severity and against `D >= 0.5`, over the held-out scores of all units pooled, and the mean and
range over the units of the per-unit AUC of healthy against `D >= 0.5`.

Feature sets: `per-case` (the `<signal>__<feature>` columns every dataset has, without the
`quality__` bookkeeping), `baseline` (the `_base_z` and `_star` columns only), `both`.

Exit status: 0 scored, 2 bad arguments or dataset, 3 a Python module is missing.
"""

import argparse
import json
import os
import sys

try:
    import numpy as np
    import pyarrow.parquet as pq
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.metrics import roc_auc_score
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"baseline_auc: missing Python module: {e.name} (pip install -r tests/python/requirements.txt)")
    sys.exit(3)


def feature_sets(columns):
    per_case = [c for c in columns if "__" in c and not c.startswith("quality__")
                and not c.endswith("_base_z") and not c.endswith("_star")]
    baseline = [c for c in columns if c.endswith("_base_z") or c.endswith("_star")]
    return {"per-case": per_case, "baseline": baseline, "both": per_case + baseline}


def held_out_scores(x, faulty, units, trees, seed):
    """Each case's P(faulty) from a forest that never saw its unit."""
    scores = np.full(len(faulty), np.nan)
    for u in np.unique(units):
        test = units == u
        rf = RandomForestClassifier(n_estimators=trees, random_state=seed, n_jobs=-1)
        rf.fit(x[~test], faulty[~test])
        scores[test] = rf.predict_proba(x[test])[:, 1]
    return scores


def auc(healthy_scores, faulty_scores):
    if len(healthy_scores) == 0 or len(faulty_scores) == 0:
        return float("nan")
    y = np.r_[np.zeros(len(healthy_scores)), np.ones(len(faulty_scores))]
    return float(roc_auc_score(y, np.r_[healthy_scores, faulty_scores]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="dataset directory made with [baseline]")
    ap.add_argument("--trees", type=int, default=300)
    ap.add_argument("--unit", default="scatter_seed", help="the unit column (default scatter_seed)")
    ap.add_argument("--json", default=None, help="also write the figures as JSON here")
    args = ap.parse_args()

    path = os.path.join(args.dir.rstrip("/") + ".baseline", "cases.parquet")
    if not os.path.isfile(path):
        print(f"baseline_auc: {path} not found: the dataset needs a [baseline] table and every case")
        return 2
    t = pq.read_table(path).to_pandas()
    t = t[t["status"] == "ok"].reset_index(drop=True)
    if args.unit not in t.columns:
        print(f"baseline_auc: no column `{args.unit}` (units): give --unit")
        return 2
    severity = t["fault_severity"].fillna(0.0).to_numpy()
    healthy = t["healthy"].to_numpy()
    units = t[args.unit].to_numpy()
    levels = sorted(set(np.round(severity[~healthy], 6)))
    out = {"cases": int(len(t)), "units": int(len(np.unique(units))), "sets": {}}
    print(f"{len(t)} ok cases, {len(np.unique(units))} units, {int(healthy.sum())} healthy; "
          f"severities {levels}")
    head = " | ".join(f"D={d:g}" for d in levels)
    print(f"| features | columns | {head} | D>=0.5 pooled | D>=0.5 per unit: mean (min-max) |")
    print("|---" * (len(levels) + 4) + "|")
    for name, cols in feature_sets(list(t.columns)).items():
        if not cols:
            continue
        x = np.nan_to_num(t[cols].to_numpy(dtype=float), nan=0.0, posinf=1e12, neginf=-1e12)
        s = held_out_scores(x, ~healthy, units, args.trees, seed=0)
        by_level = [auc(s[healthy], s[np.isclose(severity, d) & ~healthy]) for d in levels]
        big = (severity >= 0.5) & ~healthy
        pooled = auc(s[healthy], s[big])
        per_unit = [auc(s[healthy & (units == u)], s[big & (units == u)]) for u in np.unique(units)]
        per_unit = [a for a in per_unit if not np.isnan(a)]
        cells = " | ".join(f"{a:.3f}" for a in by_level)
        print(f"| {name} | {len(cols)} | {cells} | {pooled:.3f} | "
              f"{np.mean(per_unit):.3f} ({min(per_unit):.2f}-{max(per_unit):.2f}) |")
        out["sets"][name] = {"columns": len(cols), "auc_by_severity": dict(zip(map(str, levels), by_level)),
                             "auc_d_ge_0_5_pooled": pooled, "auc_d_ge_0_5_per_unit": per_unit}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
