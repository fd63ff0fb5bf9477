#!/usr/bin/env python3
"""Train a scikit-learn classifier on a gearsim sweep dataset, using its split columns.

    python3 examples/train_classifier.py DIR [--label fault_kind] [--scheme unit]

Reads the cases with pyarrow (`pq.read_table(DIR)`: exactly the case rows), keeps the ok
cases, takes every `<signal>__<feature>` column as input (not the `quality__*` bookkeeping
columns, not the parameters) and a label column as the class (default `fault_kind`, with
`healthy` for the healthy cases: every kind its own class; or any axis or label column),
trains a random forest on the train side of the `split` column (or of `split_<scheme>` with
`--scheme`) and prints its accuracy on the val and test sides with the number of cases and of
each class on every side. The sides are assigned by group (docs/dataset.md, "Splits"): no
simulation, and where units vary no unit, sits on two sides.

Exit status: 0 trained and scored, 2 bad arguments or dataset, 3 a Python module is missing.
"""

import argparse
import sys

try:
    import numpy as np
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.metrics import accuracy_score
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"train_classifier: missing Python module: {e.name} (pip install -r tests/python/requirements.txt)")
    sys.exit(3)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="dataset directory (gearsim sweep --out DIR)")
    ap.add_argument("--label", default="fault_kind", help="the column to predict (default fault_kind)")
    ap.add_argument("--scheme", default=None, help="the split scheme (a split_<scheme> column; default: `split`)")
    args = ap.parse_args()

    t = pq.read_table(args.dir)
    t = t.filter(pc.equal(t.column("status"), "ok"))
    if args.label not in t.schema.names:
        print(f"train_classifier: no column `{args.label}` in {args.dir}")
        return 2
    features = [c for c in t.schema.names if "__" in c and not c.startswith("quality__")]
    x = np.column_stack([t.column(c).to_numpy(zero_copy_only=False).astype(float) for c in features])
    keep = np.isfinite(x).all(axis=0)  # features undefined for some case (NaN) are left out
    x = x[:, keep]
    healthy = t.column("healthy").to_pylist()
    y = np.array([
        "healthy" if args.label == "fault_kind" and h else str(v)
        for v, h in zip(t.column(args.label).to_pylist(), healthy)
    ])
    column = "split" if args.scheme is None else f"split_{args.scheme}"
    if column not in t.schema.names:
        stored = [c[len("split_"):] for c in t.schema.names if c.startswith("split_")]
        print(f"train_classifier: no scheme `{args.scheme}` in {args.dir}: it stores {', '.join(stored)}")
        return 2
    split = np.array(t.column(column).to_pylist(), dtype=object)
    train = split == "train"
    print(f"cases: {len(y)} ok ({train.sum()} train, {(split == 'val').sum()} val, {(split == 'test').sum()} test, "
          f"{sum(s is None for s in split)} left out by `{column}`); {x.shape[1]} features; classes of {args.label}:")
    for c in sorted(set(y)):
        print(f"  {c}: " + ", ".join(f"{name} {int(((split == name) & (y == c)).sum())}" for name in ["train", "val", "test"]))
    if train.sum() == 0:
        print("train_classifier: no training case")
        return 2
    clf = RandomForestClassifier(n_estimators=200, random_state=0).fit(x[train], y[train])
    for name in ["train", "val", "test"]:
        m = split == name
        if m.sum() == 0:
            print(f"{name} accuracy: - (no case)")
        else:
            print(f"{name} accuracy: {accuracy_score(y[m], clf.predict(x[m])):.3f} ({m.sum()} cases)")
    top = np.argsort(clf.feature_importances_)[::-1][:5]
    names = np.array(features)[keep]
    print("most important features: " + ", ".join(names[top]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
