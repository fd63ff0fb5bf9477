#!/usr/bin/env python3
"""The PHM 2009 layout's five gear conditions, told apart on a unit no model has seen.

    python3 examples/phm2009_conditions.py DIR

DIR is a dataset of `sweeps/phm2009.toml`. Each ok case's condition is `healthy`, `chipped`
(a `broken` input pinion), `broken` (the output gear), `missing` or `eccentric`; a random
forest (300 trees, seed 0) on the feature columns (`<signal>__<feature>`, not `quality__*`) is
cross-validated leave-one-unit-out (`scatter_seed` groups). Prints a Markdown table, the
accuracy and each condition's recall, for every channel and for the accelerometers alone
(docs/benchmark.md, "The PHM 2009 layout").

Exit status: 0 scored, 2 bad arguments or dataset, 3 a Python module is missing.
"""

import sys

try:
    import numpy as np
    import pyarrow.parquet as pq
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.model_selection import LeaveOneGroupOut, cross_val_predict
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"phm2009_conditions: missing Python module: {e.name} (pip install -r tests/python/requirements.txt)")
    sys.exit(3)

CONDITIONS = ["healthy", "chipped", "broken", "missing", "eccentric"]


def condition(healthy, kind, gear):
    if healthy:
        return "healthy"
    if kind == "broken":
        return "chipped" if gear == "gear1" else "broken"
    return kind


def main(argv):
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    try:
        df = pq.read_table(argv[1]).to_pandas()
    except Exception as e:  # noqa: BLE001 - any unreadable dataset is the user's input
        print(f"phm2009_conditions: cannot read dataset {argv[1]}: {e}", file=sys.stderr)
        return 2
    missing = {"healthy", "fault_kind", "fault_gear", "scatter_seed", "status"} - set(df.columns)
    if missing:
        print(f"phm2009_conditions: {argv[1]} has no column {sorted(missing)}: not a phm2009 dataset", file=sys.stderr)
        return 2
    df = df[df["status"] == "ok"]
    y = np.array([condition(*r) for r in zip(df["healthy"], df["fault_kind"], df["fault_gear"])])
    features = [c for c in df.columns if "__" in c and not c.startswith("quality__")]
    accelerometers = [c for c in features if c.startswith("housing_accel")]
    print("| features | accuracy | " + " | ".join(CONDITIONS) + " |")
    print("|---" * (len(CONDITIONS) + 2) + "|")
    for name, cols in [("every channel", features), ("accelerometers only", accelerometers)]:
        x = np.nan_to_num(df[cols].to_numpy(dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
        forest = RandomForestClassifier(n_estimators=300, random_state=0, n_jobs=-1)
        p = cross_val_predict(forest, x, y, groups=df["scatter_seed"], cv=LeaveOneGroupOut())
        recall = [f"{(p[y == c] == c).mean():.3f}" for c in CONDITIONS]
        print(f"| {name} ({len(cols)}) | {(p == y).mean():.3f} | " + " | ".join(recall) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
