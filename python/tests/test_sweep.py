"""`gearsim.sweep` against `gearsim sweep`: the same spec gives the same dataset, cell by cell;
the same bad spec or folder the same message."""

from __future__ import annotations

import math
import struct

import pyarrow.parquet as pq
import pytest

import gearsim
from conftest import WINDOWED_SPEC, bits, cli_error, spec_json


def cells(table, column):
    """A column's cells, floats as their bit patterns (NaN and -0.0 compared exactly)."""
    out = []
    for v in table.column(column).to_pylist():
        if isinstance(v, float):
            v = struct.pack("<d", v)
        elif isinstance(v, list):
            v = [struct.pack("<d", x) if isinstance(x, float) else x for x in v]
        out.append(v)
    return out


def assert_same_table(a, b, skip=("wall_s",)):
    assert a.schema.names == b.schema.names
    assert a.schema.equals(b.schema, check_metadata=True)
    assert a.num_rows == b.num_rows
    for c in a.schema.names:
        if c not in skip:
            assert cells(a, c) == cells(b, c), c


def test_a_sweep_from_python_is_the_clis_dataset_cell_by_cell(tmp_path, cli_dataset):
    events = []
    out = tmp_path / "py"
    s = gearsim.sweep(WINDOWED_SPEC, out=out, threads=1, progress=events.append)
    assert (s.ran, s.skipped, s.not_ok, s.counts) == (12, 0, 6, {"diverged": 6, "ok": 6}), s
    assert events[0] == {"event": "start", "todo": 12, "selected": 12}
    assert sorted(e["index"] for e in events[1:]) == list(range(12))
    statuses = dict(zip(cells(gearsim.open(out).cases, "case_index"), cells(gearsim.open(out).cases, "status")))
    assert {e["index"]: e["status"] for e in events[1:]} == statuses
    py_spec, cli_spec = spec_json(out), spec_json(cli_dataset)
    assert py_spec["git_commit"] == cli_spec["git_commit"], (
        "the package and the binary were built from different commits: pip install ./python and "
        "cargo build --release -p gearsim from one checkout"
    )
    assert py_spec == cli_spec
    py, cli = s.open(), gearsim.open(cli_dataset)
    assert_same_table(py.cases, cli.cases)
    assert cells(py.cases, "status").count("ok") == 6
    w_py = pq.read_table(py.waveforms_path).sort_by([("case_index", "ascending"), ("window_index", "ascending")])
    w_cli = pq.read_table(cli.waveforms_path).sort_by([("case_index", "ascending"), ("window_index", "ascending")])
    assert_same_table(w_py, w_cli)
    # The CLI ran on 2 threads, Python on 1: the same rows either way.
    assert py.manifest["shards"]["0/1"]["case_id_digest"] == cli.manifest["shards"]["0/1"]["case_id_digest"]


def test_a_dataset_row_is_simulate_of_its_case(cli_dataset):
    spec = gearsim.load_spec(WINDOWED_SPEC)
    # The list design varies fastest: case 6 is (0.5, 2) with the first list entry.
    row = gearsim.open(cli_dataset).cases.slice(6, 1).to_pylist()[0]
    c = spec.case(6)
    assert c["id"] == row["case_id"] and row["status"] == "ok"
    assert c["description"].startswith("defect_size=0.5, defect_tooth=2, meshes.0.hertz_k=")
    case = gearsim.simulate(config=c["config"], sensor=c["sensor"], features=c["features"], seed=c["seed"])
    # A dataset names bookkeeping counts `quality__<signal>__<name>` (docs/dataset.md).
    assert bits(list(case.features.values())) == bits([row.get(k, row.get("quality__" + k)) for k in case.features])


def test_resume_and_a_held_folder(tmp_path):
    out = tmp_path / "d"
    spec = gearsim.load_spec(WINDOWED_SPEC.replace("[0.0, 0.5, 0.8]", "[0.0]"))
    first = gearsim.sweep(spec, out=out, threads=2, progress=False)
    assert first.ran == 4 and first.skipped == 0 and first.not_ok == 2
    again = gearsim.sweep(spec, out=out, threads=2, progress=False)
    assert again.ran == 0 and again.skipped == 4 and again.not_ok == 2
    with pytest.raises(gearsim.SweepError) as e:
        gearsim.sweep(spec, out=out, resume=False, progress=False)
    assert e.value.kind == "already_holds"
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(WINDOWED_SPEC.replace("[0.0, 0.5, 0.8]", "[0.0]"))
    assert str(e.value) in cli_error("sweep", str(spec_file), "--out", str(out))
    retried = gearsim.sweep(spec_file, out=out, retry_failed=True, progress=False)
    assert retried.ran == 2 and retried.counts == {"diverged": 2}
    other = gearsim.load_spec(WINDOWED_SPEC.replace("pytest-windows", "other"))
    with pytest.raises(gearsim.SweepError) as e:
        gearsim.sweep(other, out=out, progress=False)
    assert e.value.kind == "other_spec" and "holds the dataset of another spec" in str(e.value)
    with pytest.raises(gearsim.ArgumentError, match="`shard`"):
        gearsim.sweep(spec, out=tmp_path / "e", shard="3/2", progress=False)


def test_a_bad_spec_raises_spec_error_with_its_place(tmp_path):
    bad = WINDOWED_SPEC.replace("axes.defect_size = [0.0, 0.5, 0.8]", "axes.defect_size = [0.0, 1.5]")
    f = tmp_path / "bad.toml"
    f.write_text(bad)
    with pytest.raises(gearsim.SpecError) as e:
        gearsim.sweep(f, out=tmp_path / "never")
    err = e.value
    assert err.file == str(f) and err.line == bad.splitlines().index("axes.defect_size = [0.0, 1.5]") + 1
    assert err.field and "1.5" in str(err)
    assert str(err) in cli_error("sweep", str(f), "--out", str(tmp_path / "never"))
    assert not (tmp_path / "never").exists()
    with pytest.raises(gearsim.SpecError) as e:
        gearsim.load_spec("name = 'x'\n[sim]\nt_end_s = 0.1\n")
    assert e.value.field == "base" and e.value.file == "<spec>"


def test_dry_run_and_spec_facts():
    spec = gearsim.load_spec(WINDOWED_SPEC)
    assert spec.cases == 12 and spec.axes == ["defect_size", "defect_tooth", "meshes.0.hertz_k"]
    assert len(spec.hash) == 64 and spec.name == "pytest-windows"
    assert ("mesh1_force__rms", "N") in spec.feature_columns
    d = gearsim.dry_run(spec, threads=1)
    assert d["total"] == d["selected"] == 12 and len(d["first"]) == 10
    assert d["first"][0][1] == spec.case(0)["id"]
    assert d["steps_per_s"] > 0 and math.isfinite(d["estimate_s"])
    half = gearsim.dry_run(spec, threads=1, shard="1/2")
    assert half["selected"] == 6 and [f[0] for f in half["first"]] == [1, 3, 5, 7, 9, 11]
