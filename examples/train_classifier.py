#!/usr/bin/env python3
"""Train a scikit-learn classifier on a gearsim sweep dataset, using its `split` column.

    python3 examples/train_classifier.py DIR [--label defect_size]

Reads the cases with pyarrow (`pq.read_table(DIR)`: exactly the case rows), keeps the ok
cases, takes every `<signal>__<feature>` column as input (not the `quality__*` bookkeeping
columns, not the parameters) and the label axis (default `defect_size`) as the class, trains a
random forest on `split == "train"` and prints its accuracy on the val and test splits. The
split is assigned by group (docs/dataset.md, "Splits"), so near-identical cases (noise repeats
of one parameter point) never sit on both sides.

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
    ap.add_argument("--label", default="defect_size", help="the axis to predict (default defect_size)")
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
    y = np.array([str(v) for v in t.column(args.label).to_pylist()])
    split = np.array(t.column("split").to_pylist())
    train = split == "train"
    print(f"cases: {len(y)} ok ({train.sum()} train, {(split == 'val').sum()} val, {(split == 'test').sum()} test); "
          f"{x.shape[1]} features; classes of {args.label}: {sorted(set(y))}")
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
