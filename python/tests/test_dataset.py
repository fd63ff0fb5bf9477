"""`gearsim.open` on a dataset the CLI wrote: the cases, labels, splits and features as pyarrow
reads them, the windows as an (N, C, L) array equal to the rows' lists, the torch and Hugging
Face views."""

from __future__ import annotations

import importlib.util

import numpy as np
import pyarrow.parquet as pq
import pytest

import gearsim


def test_cases_labels_and_splits(cli_dataset):
    ds = gearsim.open(cli_dataset)
    t = pq.read_table(cli_dataset)
    assert len(ds) == t.num_rows == 12 and ds.name == "pytest-windows"
    assert ds.cases.column("case_index").to_pylist() == list(range(12))
    assert ds.axes == ["defect_size", "defect_tooth", "meshes.0.hertz_k"]
    labels = ds.labels()
    assert list(labels.columns[:8]) == ["case_index", "split", "status", "healthy", "fault_kind", "fault_gear", "fault_tooth", "fault_severity"]
    by_index = t.to_pandas().set_index("case_index")
    assert labels["healthy"].tolist() == by_index.loc[range(12), "healthy"].tolist()
    assert set(ds.split()) <= {"train", "val", "test"} and len(ds.split()) == 12
    assert ds.to_pandas(ok_only=True)["status"].eq("ok").all() and len(ds.to_pandas(ok_only=True)) == 6
    assert all("__" in c and not c.startswith("quality__") for c in ds.feature_columns)
    f = ds.features()
    ok = [i for i in range(12) if by_index.loc[i, "status"] == "ok"]
    assert len(f) == 6 and list(f.index) == ok and list(f.columns) == ds.feature_columns
    assert f.loc[ok[1], "mesh1_force__rms"] == by_index.loc[ok[1], "mesh1_force__rms"]
    x, y, names = ds.xy("fault_severity", split="train")
    train = [i for i in range(12) if by_index.loc[i, "split"] == "train" and by_index.loc[i, "status"] == "ok"]
    assert x.shape == (len(train), len(names)) and np.isfinite(x).all()
    expected = by_index.loc[train, "fault_severity"].to_numpy(dtype=float)
    assert np.array_equal(np.asarray(y, dtype=float), expected, equal_nan=True)
    with pytest.raises(gearsim.ArgumentError, match="`split`"):
        ds.features(split="training")
    with pytest.raises(gearsim.SweepError, match="not a gearsim dataset"):
        gearsim.open(cli_dataset / "cases")


def test_split_schemes_and_self_contained_windows(cli_dataset):
    ds = gearsim.open(cli_dataset)
    t = pq.read_table(cli_dataset).to_pandas().set_index("case_index")
    # No units, no condition axis: `random` (the default `split`) and `severity` apply.
    assert ds.schemes == ["random", "severity"]
    assert ds.split("random").tolist() == ds.split().tolist()
    for scheme in ds.schemes:
        sides = ds.split(scheme)
        # A simulation never spans two sides.
        of_sim = {}
        for sim, side in zip(t.loc[range(12), "sim_id"], sides):
            assert of_sim.setdefault(sim, side) == side, (scheme, sim)
        f = ds.features(split="train", scheme=scheme)
        assert list(f.index) == [i for i in range(12) if sides[i] == "train" and t.loc[i, "status"] == "ok"]
    with pytest.raises(gearsim.ArgumentError, match="`scheme`: `unit`"):
        ds.xy("healthy", split="train", scheme="unit")
    # Every window row carries its case's typed labels, sim_id and splits.
    w = pq.read_table(ds.waveforms_path).to_pandas()
    for c in ["sim_id", "healthy", "fault_kind", "fault_severity", "split", "split_random", "split_severity"]:
        case = t.loc[w["case_index"], c].tolist()
        assert [None if v != v else v for v in w[c].tolist()] == [None if v != v else v for v in case], c
    assert w["healthy"].notna().all() and w["sim_id"].notna().all()


def test_windows_are_the_rows_lists_flattened_and_reshaped(cli_dataset):
    ds = gearsim.open(cli_dataset)
    w = ds.windows()
    t = pq.read_table(ds.waveforms_path).sort_by([("case_index", "ascending"), ("window_index", "ascending")])
    # 0.03 s at 10 kHz in windows of 100 samples every 50: 5 windows of each of the 6 ok cases.
    assert w.x.shape == (30, 2, 100) and w.x.dtype == np.float32 and w.x.flags.c_contiguous
    assert w.signals == ["defect_tooth_accel", "mesh1_force"] and w.rate_hz == 10000
    for c, s in enumerate(w.signals):
        rows = np.array(t.column(s).to_pylist(), dtype=np.float32)  # the slow, obvious way
        assert np.array_equal(w.x[:, c, :], rows), s
    assert w.index["case_index"].tolist() == t.column("case_index").to_pylist()
    assert w.index["window_index"].tolist() == t.column("window_index").to_pylist()
    assert "healthy" in w.index and "fault_kind" in w.index
    train = ds.windows(signals=["mesh1_force"], split="train")
    keep = (w.index["split"] == "train").to_numpy()
    assert train.x.shape == (keep.sum(), 1, 100) and np.array_equal(train.x[:, 0], w.x[keep, 1])
    codes, classes = w.labels("fault_kind")
    assert classes == [None, "stiffness"] and codes.dtype == np.int64
    assert [classes[k] for k in codes] == [None if v != v or v is None else v for v in w.index["fault_kind"].tolist()]
    with pytest.raises(gearsim.ArgumentError, match="`signals`"):
        ds.windows(signals=["motor_torque"])


@pytest.mark.skipif(importlib.util.find_spec("torch") is None, reason="torch is not installed")
def test_a_torch_dataloader_iterates_the_windows(cli_dataset):
    import torch

    ds = gearsim.open(cli_dataset)
    tds = ds.torch_dataset(label="healthy")
    assert isinstance(tds, torch.utils.data.Dataset) and len(tds) == 30 and tds.classes == [False, True]
    x0, y0 = tds[0]
    assert x0.dtype == torch.float32 and tuple(x0.shape) == (2, 100) and y0.dtype == torch.int64
    assert np.array_equal(x0.numpy(), tds.windows.x[0])
    seen = 0
    for xb, yb in torch.utils.data.DataLoader(tds, batch_size=8, shuffle=True):
        assert xb.shape[1:] == (2, 100) and xb.shape[0] == yb.shape[0] <= 8
        seen += xb.shape[0]
    assert seen == 30
    expected = [int(h) for h in tds.windows.index["healthy"]]
    assert [int(tds[i][1]) for i in range(30)] == expected


@pytest.mark.skipif(importlib.util.find_spec("datasets") is None, reason="datasets is not installed")
def test_the_hugging_face_view(cli_dataset, tmp_path):
    import datasets

    ds = gearsim.open(cli_dataset)
    hf = ds.hf(cache_dir=str(tmp_path / "hf"))
    assert hf.num_rows == 12 and sorted(hf["case_index"]) == list(range(12))
    # A complete dataset: `load_dataset(DIR)` itself gives the sides, from DIR.splits/.
    parts = ds.hf(by_split=True, cache_dir=str(tmp_path / "hf"))
    direct = datasets.load_dataset(str(cli_dataset), cache_dir=str(tmp_path / "hf"))
    assert set(direct) == set(parts) and set(parts) <= {"train", "validation", "test"}
    hf_name = {"train": "train", "val": "validation", "test": "test"}
    split = dict(zip(ds.cases.column("case_index").to_pylist(), ds.split()))
    for name, part in parts.items():
        assert all(hf_name[split[i]] == name for i in part["case_index"])
        assert sorted(direct[name]["case_index"]) == sorted(part["case_index"])
    assert sum(p.num_rows for p in parts.values()) == sum(s is not None for s in split.values()) == 12
    windows = ds.hf("waveforms", by_split=True, cache_dir=str(tmp_path / "hf"))
    assert set(windows) <= {"train", "validation", "test"}
    assert sum(p.num_rows for p in windows.values()) == 30


BASELINE_SPEC = """\
name = "pytest-baseline"
master_seed = 5
repeats = 4
[base]
preset = "paper"
[sim]
t_end_s = 0.1
steady_start_s = 0.05
output_rate_hz = 20000
[features]
signals = ["mesh1_force"]
[sensor]
rate_hz = 10000
noise_snr_db = 30.0
[baseline]
min_records = 2
[run]
allow_warnings = ["base-pitch-mismatch"]
[[design]]
kind = "grid"
axes.defect_size = [0.0, 0.5]
"""


def test_the_baseline_view_scores_each_case_against_the_other_healthy_records(tmp_path, cli_dataset):
    out = tmp_path / "b"
    gearsim.sweep(BASELINE_SPEC, out, threads=2, progress=False)
    ds = gearsim.open(out)
    b = ds.baseline_cases.to_pandas()
    assert len(b) == 8 and list(b["case_index"]) == list(range(8))
    x, healthy = b["mesh1_force__rms"].to_numpy(), b["healthy"].to_numpy()
    assert healthy.sum() == 4
    for i in range(8):
        # No unit axis: the whole study is one unit; a healthy row's history leaves it out.
        hist = [j for j in range(8) if healthy[j] and j != i]
        assert b["baseline_records"][i] == len(hist)
        want = (x[i] - x[hist].mean()) / x[hist].std(ddof=1)
        assert b["mesh1_force__rms_base_z"][i] == pytest.approx(want, rel=1e-9, abs=1e-12)
    # The per-case columns are the dataset's own, unchanged.
    assert np.array_equal(b["mesh1_force__rms"].to_numpy(), ds.to_pandas()["mesh1_force__rms"].to_numpy())
    with pytest.raises(gearsim.SweepError, match=r"no baseline view: its spec has no \[baseline\]") as e:
        gearsim.open(cli_dataset).baseline_cases
    assert e.value.kind == "no_baseline"
