#!/usr/bin/env python3
"""Reads a gearsim sweep dataset with pyarrow and DuckDB and checks it against docs/dataset.md:
the documented columns and types, the row count, the keys and file key-value metadata.

    python3 tests/python/check_dataset.py DIR

Exit status: 0 all checks passed, 1 some check failed, 3 pyarrow or duckdb is not installed.
Run by crates/gearsim/tests/sweep_python.rs.
"""

import glob
import json
import os
import sys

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
    feature_cols = names[len(LEAD) + len(axes):]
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
    wfiles = parts(os.path.join(root, "waveforms"))
    if wspec and not wfiles:
        check(not ok_rows, "no waveform files only when no case is ok")
    elif wspec:
        w = pq.read_table(wfiles)
        check(w.num_rows == len(ok_rows), f"one waveform row per ok case ({w.num_rows} vs {len(ok_rows)})")
        check(w.schema.names[:2] == ["case_index", "case_id"], "waveforms keyed by case_index, case_id")
        check(w.schema.field("case_id").type == pa.string(), "waveform case_id is a string")
        n = round(wspec["duration_s"] * wspec["rate_hz"])
        for s in wspec["signals"]:
            f = w.schema.field(s)
            check(pa.types.is_list(f.type) and f.type.value_type == pa.float32(), f"waveform {s} is List<Float32>")
            lens = set(len(x) for x in w.column(s).to_pylist())
            check(lens == {n}, f"waveform {s}: {n} samples per case (got {lens})")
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
        glob_w = os.path.join(root, "waveforms", "*.parquet")
        wtypes = dict((r[0], r[1]) for r in con.execute(f"DESCRIBE SELECT * FROM read_parquet('{glob_w}')").fetchall())
        for s in wspec["signals"]:
            check(wtypes.get(s) == "FLOAT[]", f"DuckDB: waveform {s} is FLOAT[] (got {wtypes.get(s)})")
        joined = con.execute(
            f"SELECT count(*) FROM read_parquet('{glob_w}') w JOIN read_parquet('{glob_cases}') c USING (case_id)"
        ).fetchone()[0]
        check(joined == len(ok_rows), "DuckDB: waveforms join the cases on case_id")

    print(f"check_dataset: {passed} passed, {len(failures)} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
