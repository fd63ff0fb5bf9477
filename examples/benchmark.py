#!/usr/bin/env python3
"""The gearsim benchmark: fault-kind classification under the `unit` and `condition` splits.

    python3 examples/benchmark.py DIR [--schemes unit,condition] [--seeds 3] [--epochs 8]

DIR is a dataset of `sweeps/bench.toml` (or `bench-mini.toml`, or any spec with accelerometer
windows and fault kinds). The task: tell healthy from each fault kind (`fault_kind`, with
`healthy` for the healthy cases: six classes on `bench`). Two models, each trained on the
`train` side of a scheme's split column and scored on its `test` side (the `val` side is not
used: nothing here is tuned on it), over `--seeds` seeds:

* a random forest (300 trees) on the `<signal>__<feature>` columns of the ok cases;
* a small 1D-CNN (three convolution blocks, about 30 k weights) on the accelerometer windows,
  channels standardised with the train side's mean and deviation; a case's class is the
  majority vote of its windows, so both models are scored on cases.

`unit` holds out whole gearboxes; `condition` holds out the highest loads (and speeds) *and*
the units of the test side (docs/dataset.md, "Splits"), the harder shift. Prints a Markdown
table: cases per side, test accuracy and macro-F1 as mean +- standard deviation over the seeds,
the majority-class accuracy of the test side (chance), and wall time. docs/benchmark.md holds
the table for `bench`.

With `--folds K` it also prints the random forest under three cross-validation protocols over
every ok case (the split columns aside): K folds of random cases, K folds grouped by simulation
(`sim_id`: noise repeats of one simulation stay together) and K folds grouped by unit
(`--unit-column`, default `scatter_seed`: every fold's test units unseen). Per protocol: the
accuracy's mean, its standard deviation over the folds and their range; the first two against
the third are what a leak is worth, and the third's spread is the headline's interval by unit.

Exit status: 0 scored, 2 bad arguments or dataset, 3 a Python module is missing.
"""

import argparse
import os
import sys
import time

try:
    import numpy as np
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.metrics import accuracy_score, f1_score

    import gearsim
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"benchmark: missing Python module: {e.name} (pip install -r tests/python/requirements.txt ./python)")
    sys.exit(3)


def kind_labels(kinds, healthy):
    """`fault_kind` with `healthy` for the healthy cases."""
    return np.array(["healthy" if h else str(k) for k, h in zip(kinds, healthy)], dtype=object)


def forest(ds, scheme, seed):
    """Random forest on the features: (y_train, y_test, predicted, features)."""
    x_tr, k_tr, names = ds.xy("fault_kind", split="train", scheme=scheme)
    x_te, k_te, _ = ds.xy("fault_kind", split="test", scheme=scheme)
    # `fault_kind` is null exactly on the healthy cases.
    y_tr, y_te = (kind_labels(k, [v is None or v != v for v in k]) for k in (k_tr, k_te))
    clf = RandomForestClassifier(n_estimators=300, random_state=seed, n_jobs=min(2, os.cpu_count() or 1))
    clf.fit(x_tr, y_tr)
    return y_tr, y_te, clf.predict(x_te), len(names)


def cnn(ds, scheme, seed, epochs, signals):
    """1D-CNN on the windows, majority vote per case: (y_train cases, y_test, predicted)."""
    import torch
    from torch import nn

    torch.manual_seed(seed)
    torch.set_num_threads(min(2, os.cpu_count() or 1))
    tr = ds.windows(signals=signals, split="train", scheme=scheme)
    te = ds.windows(signals=signals, split="test", scheme=scheme)
    classes = sorted(set(kind_labels(tr.index["fault_kind"], tr.index["healthy"])) |
                     set(kind_labels(te.index["fault_kind"], te.index["healthy"])))
    code = {c: i for i, c in enumerate(classes)}
    y_tr = np.array([code[c] for c in kind_labels(tr.index["fault_kind"], tr.index["healthy"])])
    y_te = np.array([code[c] for c in kind_labels(te.index["fault_kind"], te.index["healthy"])])
    mean = tr.x.mean(axis=(0, 2), keepdims=True)
    std = tr.x.std(axis=(0, 2), keepdims=True) + 1e-12
    x_tr = torch.from_numpy((tr.x - mean) / std)
    x_te = torch.from_numpy((te.x - mean) / std)
    c = x_tr.shape[1]
    model = nn.Sequential(
        nn.Conv1d(c, 16, 33, stride=2, padding=16), nn.BatchNorm1d(16), nn.ReLU(), nn.MaxPool1d(4),
        nn.Conv1d(16, 32, 17, padding=8), nn.BatchNorm1d(32), nn.ReLU(), nn.MaxPool1d(4),
        nn.Conv1d(32, 64, 9, padding=4), nn.BatchNorm1d(64), nn.ReLU(), nn.AdaptiveAvgPool1d(1),
        nn.Flatten(), nn.Linear(64, len(classes)),
    )
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    loss = nn.CrossEntropyLoss()
    target = torch.from_numpy(y_tr)
    g = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        model.train()
        for idx in torch.randperm(len(target), generator=g).split(64):
            opt.zero_grad()
            loss(model(x_tr[idx]), target[idx]).backward()
            opt.step()
    model.eval()
    with torch.no_grad():
        pred = torch.cat([model(b).argmax(1) for b in x_te.split(512)]).numpy()
    # One vote per window; a case takes its windows' most common class (ties: the lowest code).
    cases = te.index["case_index"].to_numpy()
    order = np.unique(cases)
    votes = np.zeros((len(order), len(classes)), dtype=int)
    np.add.at(votes, (np.searchsorted(order, cases), pred), 1)
    truth = np.zeros(len(order), dtype=int)
    truth[np.searchsorted(order, cases)] = y_te
    first = tr.index.drop_duplicates("case_index")
    names = np.array(classes, dtype=object)
    return kind_labels(first["fault_kind"], first["healthy"]), names[truth], names[votes.argmax(1)], x_tr.shape


def protocols(ds, folds, unit_column, seed):
    """The forest's test accuracy per fold under random, by-simulation and by-unit K-fold:
    [(protocol, [accuracy per fold])]."""
    from sklearn.model_selection import GroupKFold, KFold

    x, kinds, _ = ds.xy("fault_kind")
    y = kind_labels(kinds, [v is None or v != v for v in kinds])
    ok = ds.features().index
    lab = ds.cases.select(["case_index", "sim_id", unit_column]).to_pandas().set_index("case_index").loc[ok]
    out = []
    for name, splitter, groups in [
        ("random cases", KFold(folds, shuffle=True, random_state=seed), None),
        ("grouped by simulation", GroupKFold(folds), lab["sim_id"].to_numpy()),
        (f"grouped by unit ({unit_column})", GroupKFold(folds), lab[unit_column].to_numpy()),
    ]:
        scores = []
        for tr, te in splitter.split(x, y, groups):
            clf = RandomForestClassifier(n_estimators=300, random_state=seed, n_jobs=min(2, os.cpu_count() or 1))
            scores.append(accuracy_score(y[te], clf.fit(x[tr], y[tr]).predict(x[te])))
        out.append((name, scores))
    return out


def mean_sd(values):
    v = np.asarray(values, dtype=float)
    return f"{v.mean():.3f} +- {v.std(ddof=1) if len(v) > 1 else 0.0:.3f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="dataset directory (gearsim sweep sweeps/bench.toml --out DIR)")
    ap.add_argument("--schemes", default="unit,condition", help="split schemes, comma-separated (default unit,condition)")
    ap.add_argument("--seeds", type=int, default=3, help="seeds per model and scheme (default 3)")
    ap.add_argument("--epochs", type=int, default=8, help="CNN training epochs (default 8)")
    ap.add_argument("--models", default="forest,cnn", help="forest, cnn or both (default)")
    ap.add_argument("--folds", type=int, default=0, help="also the forest under random, by-simulation and by-unit K-fold (default 0: not)")
    ap.add_argument("--unit-column", default="scatter_seed", help="the column naming the unit, for --folds (default scatter_seed)")
    args = ap.parse_args()
    if args.seeds < 1 or args.epochs < 1 or args.folds == 1 or args.folds < 0:
        print("benchmark: --seeds and --epochs must be at least 1, --folds 0 or at least 2")
        return 2
    try:
        ds = gearsim.open(args.dir)
    except gearsim.GearsimError as e:
        print(f"benchmark: {e}")
        return 2
    schemes = [s for s in args.schemes.split(",") if s]
    missing = [s for s in schemes if s not in ds.schemes]
    if missing:
        print(f"benchmark: {args.dir} stores no split for {', '.join(missing)} (it stores {', '.join(ds.schemes)})")
        return 2
    models = [m for m in args.models.split(",") if m]
    if not set(models) <= {"forest", "cnn"}:
        print(f"benchmark: --models: {args.models}: forest, cnn or both")
        return 2
    signals = ["housing_accel_top", "housing_accel_side"]
    print(f"dataset: {ds.name}, {len(ds)} cases; seeds {args.seeds}, CNN epochs {args.epochs}\n")
    print("| model | input | split | train cases | test cases | test accuracy | test macro-F1 | chance | wall s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for scheme in schemes:
        for model in models:
            acc, f1, wall = [], [], []
            for seed in range(args.seeds):
                t0 = time.perf_counter()
                if model == "forest":
                    y_tr, y_te, pred, n_feat = forest(ds, scheme, seed)
                    what = f"{n_feat} features"
                else:
                    y_tr, y_te, pred, shape = cnn(ds, scheme, seed, args.epochs, signals)
                    what = f"{shape[0]} windows {shape[1]}x{shape[2]}"
                wall.append(time.perf_counter() - t0)
                acc.append(accuracy_score(y_te, pred))
                f1.append(f1_score(y_te, pred, average="macro"))
            _, counts = np.unique(y_te, return_counts=True)
            chance = counts.max() / counts.sum()
            name = "random forest" if model == "forest" else "1D-CNN"
            print(f"| {name} | {what} | {scheme} | {len(y_tr)} | {len(y_te)} | {mean_sd(acc)} | {mean_sd(f1)} | "
                  f"{chance:.3f} | {np.median(wall):.1f} |", flush=True)
    if args.folds:
        if args.unit_column not in ds.cases.schema.names:
            print(f"benchmark: --unit-column: no column `{args.unit_column}` in {args.dir}")
            return 2
        print(f"\nrandom forest, {args.folds}-fold cross-validation over every ok case:\n")
        print("| protocol | test accuracy, mean +- sd over folds | folds' range |")
        print("|---|---|---|")
        for name, scores in protocols(ds, args.folds, args.unit_column, 0):
            print(f"| {name} | {mean_sd(scores)} | {min(scores):.3f} - {max(scores):.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
