#!/usr/bin/env python3
"""Reads a gearsim sweep dataset with pyarrow and DuckDB and checks it against docs/dataset.md:
the documented columns and types, the row count, the keys and file key-value metadata; then
points every reader at the dataset folder with no options (pyarrow, pandas, Polars, DuckDB
`DIR/**/*.parquet`, Hugging Face `datasets`) and checks each returns exactly the case rows.
Polars, pandas and `datasets` are optional (skipped with a message) unless GEARSIM_REQUIRE_PY=1.

    python3 tests/python/check_dataset.py DIR

Exit status: 0 all checks passed, 1 some check failed, 3 pyarrow or duckdb is not installed.
Run by crates/gearsim/tests/sweep_python.rs.
"""

import glob
import json
import os
import sys
import tempfile

try:
    import duckdb
    import pyarrow as pa
    import pyarrow.parquet as pq
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"check_dataset: missing Python module: {e.name} (pip install -r tests/python/requirements.txt)")
    sys.exit(3)

LEAD = [
    ("case_index", pa.uint64()),
    ("case_id", pa.string()),
    ("sim_id", pa.string()),
    ("healthy", pa.bool_()),
    ("fault_kind", pa.string()),
    ("fault_gear", pa.string()),
    ("fault_tooth", pa.int64()),
    ("fault_severity", pa.float64()),
    ("status", pa.string()),
    ("error", pa.string()),
    ("wall_s", pa.float64()),
    ("seed", pa.uint64()),
    ("repeat", pa.uint32()),
    ("diverged_t_s", pa.float64()),
    ("diverged_step", pa.uint64()),
    ("diverged_at", pa.string()),
]
AXIS_TYPES = {"float64": pa.float64(), "int64": pa.int64(), "utf8": pa.string(), "boolean": pa.bool_()}
DUCK_AXIS_TYPES = {"float64": "DOUBLE", "int64": "BIGINT", "utf8": "VARCHAR", "boolean": "BOOLEAN"}
STATUSES = {"ok", "failed", "diverged", "timeout", "stalled"}
# The `split` column's sides and their Hugging Face names.
HF_SIDES = {"train": "train", "val": "validation", "test": "test"}
FILE_KEYS = [
    "gearsim.spec",
    "gearsim.spec_hash",
    "gearsim.base_config",
    "gearsim.version",
    "gearsim.model_version",
    "gearsim.git_commit",
    "gearsim.shard",
    "gearsim.feature_units",
    "gearsim.axes",
    "gearsim.table",
]

failures = []
passed = 0


def check(cond, what):
    global passed
    if cond:
        passed += 1
    else:
        failures.append(what)
        print(f"FAIL: {what}")


def parts(d):
    return sorted(p for p in glob.glob(os.path.join(d, "*.parquet")) if not os.path.basename(p).startswith("."))


def main(root):
    with open(os.path.join(root, "_spec.json")) as f:
        stored = json.load(f)
    spec, spec_hash, total = stored["spec"], stored["spec_hash"], stored["total_cases"]
    axes = spec["axes"]
    cases_dir = os.path.join(root, "cases")
    files = parts(cases_dir)
    check(files, "cases/ holds part files")

    # --- pyarrow: schema, rows, keys, metadata
    table = pq.read_table(files)
    schema = table.schema
    names = schema.names
    check(table.num_rows == total, f"row count {table.num_rows} == spec cases {total}")
    for i, (name, ty) in enumerate(LEAD):
        check(names[i] == name, f"column {i} is {name} (got {names[i]})")
        check(schema.field(name).type == ty, f"{name} is {ty} (got {schema.field(name).type})")
    for k, a in enumerate(axes):
        col = names[len(LEAD) + k]
        check(col == a["name"], f"axis column {len(LEAD) + k} is {a['name']} (got {col})")
        check(schema.field(col).type == AXIS_TYPES[a["type"]], f"axis {col} is {a['type']}")
    split_at = len(LEAD) + len(axes)
    check(names[split_at] == "split" and schema.field("split").type == pa.string(), "the split column follows the axes")
    check(set(table.column("split").to_pylist()) <= {"train", "val", "test", None}, "split is train, val, test or null")
    schemes = [c for c in names[split_at + 1:] if c.startswith("split_")]
    check(names[split_at + 1:split_at + 1 + len(schemes)] == schemes and "split_random" in schemes,
          f"the split_<scheme> columns follow split ({schemes})")
    for c in schemes:
        check(c[len("split_"):] in {"random", "unit", "condition", "severity"}, f"{c} names a scheme")
        check(schema.field(c).type == pa.string(), f"{c} is a string")
        sides = {}
        for sim, side in zip(table.column("sim_id").to_pylist(), table.column(c).to_pylist()):
            if side is not None:
                check(sides.setdefault(sim, side) == side, f"{c}: simulation {sim} on one side")
    feature_cols = names[split_at + 1 + len(schemes):]
    meta = pq.read_metadata(files[0]).metadata
    units = json.loads(meta[b"gearsim.feature_units"])
    check(sorted(feature_cols) == sorted(units), "feature columns are those of gearsim.feature_units")
    check(len(feature_cols) > 0, "there are feature columns")
    for c in feature_cols:
        f = schema.field(c)
        check(f.type == pa.float64() and "__" in c, f"feature {c} is a float64 <signal>__<feature>")
        check((f.metadata or {}).get(b"unit", b"").decode() == units[c], f"feature {c} carries its unit")
    idx = table.column("case_index").to_pylist()
    check(sorted(idx) == list(range(total)), "case_index covers 0..N-1 exactly once")
    ids = table.column("case_id").to_pylist()
    check(len(set(ids)) == total and all(len(i) == 16 and int(i, 16) >= 0 for i in ids), "case_id: unique 16 hex digits")
    # Labels: healthy exactly when no fault kind; kind, gear, tooth, severity null together.
    healthy = table.column("healthy").to_pylist()
    kinds = table.column("fault_kind").to_pylist()
    labels = zip(healthy, kinds, table.column("fault_gear").to_pylist(),
                 table.column("fault_tooth").to_pylist(), table.column("fault_severity").to_pylist())
    check(all(h == (k is None) and (k is None) == (g is None) == (t is None) == (v is None)
              and (v is None or v > 0) for h, k, g, t, v in labels),
          "labels: healthy rows have null kind, gear, tooth and severity; others have all four")
    sims = table.column("sim_id").to_pylist()
    check(all(len(i) == 16 and int(i, 16) >= 0 for i in sims), "sim_id: 16 hex digits")
    status = table.column("status").to_pylist()
    errors = table.column("error").to_pylist()
    check(set(status) <= STATUSES, f"statuses {set(status)} are documented")
    check(all((s == "ok") == (e is None) for s, e in zip(status, errors)), "error is null exactly for ok rows")
    ok_rows = [i for i, s in enumerate(status) if s == "ok"]
    first_feature = table.column(feature_cols[0]).to_pylist()
    check(all(first_feature[i] is None for i, s in enumerate(status) if s != "ok"), "features are null for rows not ok")
    check(all(w >= 0 for w in table.column("wall_s").to_pylist()), "wall_s >= 0")
    # Divergence columns: set exactly on diverged rows, consistent with the error message.
    dt = table.column("diverged_t_s").to_pylist()
    ds = table.column("diverged_step").to_pylist()
    da = table.column("diverged_at").to_pylist()
    t_end = spec["base"]["sim"]["t_end_s"]
    for i, s in enumerate(status):
        div = s == "diverged"
        check((dt[i] is not None) == div and (ds[i] is not None) == div and (da[i] is not None) == div,
              f"row {i} ({s}): diverged_* columns are set exactly when diverged")
        if div:
            check(0 <= dt[i] <= t_end and ds[i] >= 0 and len(da[i]) > 0,
                  f"row {i}: diverged_t_s {dt[i]} in [0, {t_end}], step {ds[i]}, at {da[i]!r}")
            check(f"(step {ds[i]})" in errors[i] and da[i] in errors[i],
                  f"row {i}: error message names the step and place ({errors[i]!r})")
    check(schema.field("diverged_t_s").metadata.get(b"unit") == b"s", "diverged_t_s carries unit s")
    for p in files:
        m = pq.read_metadata(p).metadata
        for k in FILE_KEYS:
            check(k.encode() in m, f"{os.path.basename(p)} has metadata {k}")
        check(m[b"gearsim.spec_hash"].decode() == spec_hash, f"{os.path.basename(p)}: spec hash")
        check(json.loads(m[b"gearsim.spec"])["name"] == spec["name"], f"{os.path.basename(p)}: spec JSON")
        check("gears" in json.loads(m[b"gearsim.base_config"]), f"{os.path.basename(p)}: base config JSON")
        check(m[b"gearsim.table"] == b"cases", f"{os.path.basename(p)}: table = cases")

    # --- waveforms
    wspec = spec.get("waveforms")
    wdir = os.path.normpath(root) + ".waveforms"
    wfiles = parts(wdir)
    check(not os.path.exists(os.path.join(root, "waveforms")), "no waveforms/ inside the dataset folder")
    if wspec and not wfiles:
        check(not ok_rows, "no waveform files only when no case is ok")
    elif wspec:
        w = pq.read_table(wfiles)
        check(w.schema.names[:2] == ["case_index", "case_id"], "waveforms keyed by case_index, case_id")
        check(w.schema.field("case_id").type == pa.string(), "waveform case_id is a string")
        n = round(wspec["duration_s"] * wspec["rate_hz"])
        win = wspec.get("window")
        if win:
            length = round(win["length_s"] * wspec["rate_hz"])
            hop = round(win["hop_s"] * wspec["rate_hz"])
            per_case = (n - length) // hop + 1 if n >= length else 0
            check(w.num_rows == per_case * len(ok_rows), f"{per_case} windows per ok case ({w.num_rows} rows)")
            names_w = w.schema.names
            check(names_w[2:4] == ["window_index", "t_start_s"], f"window columns follow the keys ({names_w[:4]})")
            for a in axes:
                check(a["name"] in names_w, f"windows carry the axis {a['name']}")
            check("split" in names_w, "windows carry the split")
            for c in ["sim_id", "healthy", "fault_kind", "fault_gear", "fault_tooth", "fault_severity", *schemes]:
                check(c in names_w, f"windows carry `{c}`")
            by_case = {k: dict(zip(table.column_names, row)) for k, row in zip(
                table.column("case_index").to_pylist(),
                zip(*[table.column(c).to_pylist() for c in table.column_names]))}
            for c in ["sim_id", "healthy", "fault_kind", "fault_severity", *schemes]:
                check(all(by_case[k][c] == v for k, v in zip(w.column("case_index").to_pylist(), w.column(c).to_pylist())),
                      f"a window has its case's `{c}`")
            wi = w.column("window_index").to_pylist()
            ci = w.column("case_index").to_pylist()
            check(all(wi[k] == (wi[k - 1] + 1 if ci[k] == ci[k - 1] else 0) for k in range(1, len(wi))) and (not wi or wi[0] == 0),
                  "window_index counts 0.. within each case")
            ts = w.column("t_start_s").to_pylist()
            check(all(abs(t - (wspec["start_s"] + i * hop / wspec["rate_hz"])) < 1e-9 for t, i in zip(ts, wi)),
                  "t_start_s = start_s + window_index * hop")
            c_split = dict(zip(table.column("case_index").to_pylist(), table.column("split").to_pylist()))
            check(all(c_split[c] == sp for c, sp in zip(ci, w.column("split").to_pylist())), "a window has its case's split")
            n = length
        else:
            check(w.num_rows == len(ok_rows), f"one waveform row per ok case ({w.num_rows} vs {len(ok_rows)})")
        for s in wspec["signals"]:
            f = w.schema.field(s)
            check(pa.types.is_list(f.type) and f.type.value_type == pa.float32(), f"waveform {s} is List<Float32>")
            lens = set(len(x) for x in w.column(s).to_pylist())
            check(lens == {n}, f"waveform {s}: {n} samples per row (got {lens})")
        check(set(w.column("case_id").to_pylist()) <= set(ids), "waveform case ids are case ids")
    else:
        check(not wfiles, "no waveform files without [waveforms]")

    # --- DuckDB: the same dataset through SQL
    con = duckdb.connect()
    glob_cases = os.path.join(cases_dir, "*.parquet")
    n = con.execute(f"SELECT count(*), count(DISTINCT case_id) FROM read_parquet('{glob_cases}')").fetchone()
    check(n == (total, total), f"DuckDB: {n} rows and distinct ids == {total}")
    types = dict((r[0], r[1]) for r in con.execute(f"DESCRIBE SELECT * FROM read_parquet('{glob_cases}')").fetchall())
    for name, want in [("case_index", "UBIGINT"), ("case_id", "VARCHAR"), ("status", "VARCHAR"), ("wall_s", "DOUBLE"),
                       ("seed", "UBIGINT"), ("repeat", "UINTEGER"), ("diverged_t_s", "DOUBLE"),
                       ("diverged_step", "UBIGINT"), ("diverged_at", "VARCHAR")]:
        check(types.get(name) == want, f"DuckDB: {name} is {want} (got {types.get(name)})")
    for a in axes:
        check(types.get(a["name"]) == DUCK_AXIS_TYPES[a["type"]], f"DuckDB: axis {a['name']} type")
    check(all(types.get(c) == "DOUBLE" for c in feature_cols), "DuckDB: features are DOUBLE")
    kv = con.execute(
        f"SELECT decode(key), decode(value) FROM parquet_kv_metadata('{glob_cases}') WHERE decode(key) = 'gearsim.spec_hash'"
    ).fetchall()
    check(len(kv) == len(files) and all(v == spec_hash for _, v in kv), "DuckDB: gearsim.spec_hash in every file")
    by_status = dict(con.execute(f"SELECT status, count(*) FROM read_parquet('{glob_cases}') GROUP BY status").fetchall())
    check(sum(by_status.values()) == total, f"DuckDB: statuses {by_status}")
    n_div = con.execute(
        f"SELECT count(*) FROM read_parquet('{glob_cases}') WHERE diverged_step IS NOT NULL AND status = 'diverged'"
    ).fetchone()[0]
    check(n_div == by_status.get("diverged", 0), f"DuckDB: {n_div} rows with diverged_step == diverged rows")
    if axes:
        a = axes[0]["name"]
        con.execute(f'SELECT "{a}", avg("{feature_cols[0]}") FROM read_parquet(\'{glob_cases}\') GROUP BY 1').fetchall()
    if wspec and wfiles:
        glob_w = os.path.join(wdir, "*.parquet")
        wtypes = dict((r[0], r[1]) for r in con.execute(f"DESCRIBE SELECT * FROM read_parquet('{glob_w}')").fetchall())
        for s in wspec["signals"]:
            check(wtypes.get(s) == "FLOAT[]", f"DuckDB: waveform {s} is FLOAT[] (got {wtypes.get(s)})")
        joined = con.execute(
            f"SELECT count(*) FROM read_parquet('{glob_w}') w JOIN read_parquet('{glob_cases}') c USING (case_id)"
        ).fetchone()[0]
        per = w_rows_per_case(wspec)
        check(joined == len(ok_rows) * per, "DuckDB: waveforms join the cases on case_id")

    readers(root, total, wspec, len(ok_rows) * w_rows_per_case(wspec) if wspec and wfiles else 0)

    print(f"check_dataset: {passed} passed, {len(failures)} failed")
    return 1 if failures else 0


def w_rows_per_case(wspec):
    """Waveform rows per ok case: 1, or the number of windows."""
    win = wspec.get("window") if wspec else None
    if not win:
        return 1
    n = round(wspec["duration_s"] * wspec["rate_hz"])
    length, hop = round(win["length_s"] * wspec["rate_hz"]), round(win["hop_s"] * wspec["rate_hz"])
    return (n - length) // hop + 1 if n >= length else 0


def optional(name):
    """Imports an optional reader; missing is a failure only with GEARSIM_REQUIRE_PY=1."""
    try:
        return __import__(name)
    except ImportError:
        if os.environ.get("GEARSIM_REQUIRE_PY") == "1":
            check(False, f"python module {name} is installed (GEARSIM_REQUIRE_PY=1)")
        else:
            print(f"check_dataset: skipped the {name} checks: not installed")
        return None


def readers(root, total, wspec, wave_rows):
    """Every reader, pointed at the dataset folder with no options, sees exactly the cases."""
    glob_all = os.path.join(root, "**", "*.parquet")
    t = pq.read_table(root)
    check(t.num_rows == total, f"pq.read_table(DIR): {t.num_rows} rows == {total} cases")
    check(t.column("status").null_count == 0, "pq.read_table(DIR): no all-null rows")
    md = t.schema.metadata or {}
    for k in ["gearsim.spec", "gearsim.spec_hash", "gearsim.version", "gearsim.model_version", "gearsim.git_commit"]:
        check(k.encode() in md, f"pq.read_table(DIR).schema.metadata has {k}")
    check(json.loads(md.get(b"gearsim.spec", b"{}")).get("axes") is not None, "schema metadata gearsim.spec is the spec JSON")
    wall = t.schema.field("wall_s").metadata or {}
    check(wall.get(b"unit") == b"s" and wall.get(b"description"), "wall_s field metadata: unit s and a description")
    feats = [c for c in t.schema.names if "__" in c and not c.startswith("quality__")]
    fm = t.schema.field(feats[0]).metadata or {}
    check(b"unit" in fm and fm.get(b"description"), f"feature {feats[0]} field metadata: unit and description")
    check(not [c for c in t.schema.names if c.endswith("__tsa_revolutions") and not c.startswith("quality__")],
          "no *__tsa_revolutions feature columns (bookkeeping is quality__*)")
    con = duckdb.connect()
    n = con.execute(f"SELECT count(*), count(status) FROM read_parquet('{glob_all}')").fetchone()
    check(n == (total, total), f"DuckDB read_parquet('DIR/**/*.parquet'): {n} == {total} rows")
    pd = optional("pandas")
    if pd is not None:
        df = pd.read_parquet(root)
        check(len(df) == total, f"pandas.read_parquet(DIR): {len(df)} rows == {total}")
        check(df.attrs.get("gearsim", {}).get("spec_hash") is not None, "pandas df.attrs['gearsim'] holds the spec hash")
    pl = optional("polars")
    if pl is not None:
        df = pl.read_parquet(glob_all)
        check(df.height == total, f"pl.read_parquet('DIR/**/*.parquet'): {df.height} rows == {total}")
        lz = pl.scan_parquet(glob_all).select(pl.len()).collect().item()
        check(lz == total, f"pl.scan_parquet('DIR/**/*.parquet'): {lz} rows == {total}")
    hf = optional("datasets")
    if hf is not None:
        with tempfile.TemporaryDirectory() as cache:
            ds = hf.load_dataset(root, cache_dir=cache)
            if os.path.isdir(root.rstrip("/") + ".splits"):
                # A complete dataset: the sides of the `split` column, from the split views.
                sides = t.column("split").to_pylist()
                want = {hf_side: sum(s == side for s in sides) for side, hf_side in HF_SIDES.items()}
                got = {k: len(v) for k, v in ds.items()}
                check(got == {k: n for k, n in want.items() if n},
                      f"datasets.load_dataset(DIR): splits {got} == the `split` column's {want}")
                on_side = all(HF_SIDES[r] == k for k, v in ds.items() for r in v["split"])
                check(on_side, "load_dataset(DIR): every row on the side its `split` says")
                every = hf.load_dataset(root, "all", cache_dir=cache)
                rows = sum(len(v) for v in every.values())
                check(rows == total, f"datasets.load_dataset(DIR, 'all'): {rows} rows == {total}")
            else:
                rows = sum(len(v) for v in ds.values())
                check(rows == total, f"datasets.load_dataset(DIR): {rows} rows == {total}")
            if wspec and wave_rows:
                w = hf.load_dataset(root, "waveforms", cache_dir=cache)
                wr = sum(len(v) for v in w.values())
                check(wr == wave_rows, f"load_dataset(DIR, 'waveforms'): {wr} rows == {wave_rows}")
    card = os.path.join(root, "_README.md")
    check(os.path.exists(card), "the dataset card _README.md exists")
    if os.path.exists(card):
        text = open(card).read()
        check(text.startswith("---\nconfigs:") and "config_name: cases" in text, "card: YAML front matter with configs")
        check("gearsim" in text and "commit" in text, "card: version and commit")


if __name__ == "__main__":
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
