"""`gearsim.simulate`, `simulate_many` and `Config` against the CLI: the same case gives the
same bits, the same bad input the same message."""

from __future__ import annotations

import _thread
import json
import pickle
import threading
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

import gearsim
from conftest import bits, cli_error, run_cli


def read_columns(path):
    t = pq.read_table(path)
    return t.schema.names, [t.column(n).to_numpy() for n in t.schema.names]


def assert_case_is_the_clis(case, out, stdout):
    names, cols = read_columns(out / "signals.parquet")
    assert names == ["t_s", *case.signals], names
    assert bits(cols[0]) == bits(case.t_s)
    for name, col in zip(names[1:], cols[1:]):
        assert bits(col) == bits(case.signals[name]), name
    fnames, fcols = read_columns(out / "features.parquet")
    assert fnames == list(case.features)
    assert bits([c[0] for c in fcols]) == bits(list(case.features.values()))
    summary = json.loads(stdout)
    assert summary["steps"] == case.steps and summary["samples"] == case.samples
    assert summary["solver"] == case.solver
    for name, s in summary["signals"].items():
        assert bits([s[k] for k in sorted(s)]) == bits([case.summary[name][k] for k in sorted(s)]), name
    power = {k: v for k, v in case.power.items() if k != "efficiency"}
    assert summary["power"] == power
    assert gearsim.Config.from_file(out / "config.toml") == case.config


def test_simulate_equals_gearsim_simulate_out_to_the_bit(tmp_path):
    case = gearsim.simulate(preset="rig", set={"defects.0.size": 0.5, "load.torque_n_m": 40}, t_end=0.2)
    out = tmp_path / "cli"
    p = run_cli(
        "simulate", "--preset", "rig", "--set", "defects.0.size=0.5", "--set", "load.torque_n_m=40",
        "--t-end", "0.2", "--out", str(out), "--json",
    )
    assert_case_is_the_clis(case, out, p.stdout)
    # --t-end moved the steady window into the shortened run, as the CLI does.
    assert case.steady_start_s == 0.1 and case.t_end_s == 0.2
    assert case.power["input_w"] > 0 and 0.9 < case.power["efficiency"] < 1.0


def test_a_sensor_chain_features_and_seed_as_the_clis(tmp_path):
    sensor = {"rate_hz": 20000, "noise_snr_db": 30.0, "adc_bits": 16}
    features = {"signals": ["housing_accel_*"]}
    (tmp_path / "sensor.toml").write_text("rate_hz = 20000\nnoise_snr_db = 30.0\nadc_bits = 16\n")
    (tmp_path / "features.toml").write_text('signals = ["housing_accel_*"]\n')
    cfg = gearsim.preset("rig").set("sim.t_end_s", 0.3).set("sim.steady_start_s", 0.1)
    cfg_file = tmp_path / "model.toml"
    cfg_file.write_text(cfg.to_toml())
    case = gearsim.simulate(config=cfg_file, sensor=sensor, features=features, seed=5)
    out = tmp_path / "cli"
    p = run_cli(
        "simulate", "--config", str(cfg_file), "--sensor", str(tmp_path / "sensor.toml"),
        "--features", str(tmp_path / "features.toml"), "--seed", "5", "--out", str(out), "--json",
    )
    assert_case_is_the_clis(case, out, p.stdout)
    assert all(k.startswith("housing_accel_") for k in case.features)
    # The record is what the sensor saw: 20 kHz, noisy, so not the solver's 100 kHz samples.
    assert case.record.rate_hz == pytest.approx(20000) and case.signals.rate_hz == pytest.approx(100000)
    again = gearsim.simulate(config=cfg, sensor=sensor, features=features, seed=6)
    assert bits(again.record["housing_accel_top"]) != bits(case.record["housing_accel_top"])
    # TOML text and dicts are one parser.
    same = gearsim.simulate(config=cfg, sensor=(tmp_path / "sensor.toml").read_text(), features=features, seed=5)
    assert bits(list(same.features.values())) == bits(list(case.features.values()))


def test_signals_are_numpy_views_of_the_solver_buffers():
    case = gearsim.simulate(t_end=0.02, signals=["gear*_omega", "mesh1_force"])
    assert list(case.signals) == ["gear1_omega", "gear2_omega", "gear3_omega", "gear4_omega", "mesh1_force"]
    a = case.signals["mesh1_force"]
    assert a.dtype == np.float64 and a.shape == case.t_s.shape == (case.samples,)
    assert isinstance(a.base, gearsim._native.Column) and a.base.__array_interface__["data"][0] == a.ctypes.data
    assert np.shares_memory(a, case.signals["mesh1_force"])
    a[0] = 123.0  # writable, and the same memory
    assert case.signals["mesh1_force"][0] == 123.0
    # The summary covers every signal, selected or not.
    assert "motor_torque" in case.summary and "motor_torque" not in case.signals
    frame = case.signals.to_frame()
    assert list(frame.columns) == list(case.signals) and frame.index.name == "t_s"
    row = case.features_row("c")
    assert row.name == "c" and len(row) == len(case.features)


def test_simulate_many_equals_simulate_on_any_thread_count():
    configs = [gearsim.preset("paper").set("defects.0.size", d).set("sim.t_end_s", 0.1).set("sim.steady_start_s", 0.05) for d in (0.0, 0.3, 0.6, 0.9)]
    one = [gearsim.simulate(config=c) for c in configs]
    for threads in (1, 2, 3):
        seen = []
        many = gearsim.simulate_many(configs, threads=threads, progress=lambda done, total: seen.append((done, total)))
        assert seen == [(i, 4) for i in range(1, 5)]
        for a, b in zip(one, many):
            assert a.config == b.config
            assert bits(list(a.features.values())) == bits(list(b.features.values()))
            for name in a.signals:
                assert bits(a.signals[name]) == bits(b.signals[name]), (threads, name)
    # The defect changes the result: the comparison above could fail.
    assert bits(one[0].signals["defect_tooth_accel"]) != bits(one[3].signals["defect_tooth_accel"])


def test_bad_values_raise_the_named_error_with_the_clis_message():
    with pytest.raises(gearsim.ConfigError) as e:
        gearsim.simulate(set={"meshes.0.gap_m": -1e-6}, t_end=0.01)
    assert e.value.field == "meshes.0.gap_m" and e.value.value and e.value.allowed
    assert str(e.value) in cli_error("simulate", "--set", "meshes.0.gap_m=-1e-6", "--t-end", "0.01")
    assert isinstance(e.value, ValueError)
    with pytest.raises(gearsim.ConfigError) as e:
        gearsim.preset("paper").set("meshes.0.gapp", 1.0)
    assert e.value.field == "meshes.0.gapp" and "unknown field `gapp`" in str(e.value)
    assert str(e.value) in cli_error("simulate", "--set", "meshes.0.gapp=1.0")
    with pytest.raises(gearsim.ConfigError) as e:
        gearsim.preset("paper").set("sim.dt_s", float("nan"))
    assert e.value.field == "sim.dt_s"
    assert str(e.value) in cli_error("simulate", "--set", "sim.dt_s=NaN")
    with pytest.raises(gearsim.ArgumentError, match="unknown preset `rug`; presets are: paper, rig, phm2009"):
        gearsim.preset("rug")
    with pytest.raises(gearsim.FeatureError, match="unknown field `rate`"):
        gearsim.simulate(t_end=0.01, sensor={"rate": 1000})
    with pytest.raises(gearsim.ArgumentError, match="`signals`: `gear9_\\*` matches no signal"):
        gearsim.simulate(t_end=0.01, signals=["gear9_*"])
    with pytest.raises(gearsim.ConfigError) as e:
        gearsim.Config.from_toml("[sim]\nt_end_s = 'x'\n")
    assert e.value.field is None


def test_a_divergence_is_a_simulation_error_with_its_place():
    with pytest.raises(gearsim.SimulationError) as e:
        gearsim.simulate(set={"meshes.0.hertz_k": 1e16}, t_end=0.05)
    err = e.value
    assert err.kind == "diverged" and err.step > 0 and 0 < err.time_s < 0.05 and err.location
    assert str(err) in cli_error("simulate", "--set", "meshes.0.hertz_k=1e16", "--t-end", "0.05")
    good = gearsim.preset("paper").set("sim.t_end_s", 0.02).set("sim.steady_start_s", 0.01)
    bad = good.copy().set("meshes.0.hertz_k", 1e16)
    out = gearsim.simulate_many([good, bad, good], threads=2, errors="return")
    assert isinstance(out[0], gearsim.Case) and isinstance(out[2], gearsim.Case)
    assert isinstance(out[1], gearsim.SimulationError) and out[1].index == 1
    with pytest.raises(gearsim.SimulationError) as e:
        gearsim.simulate_many([good, bad], threads=2)
    assert e.value.index == 1


def test_config_round_trips_and_set_chains(tmp_path):
    rig = gearsim.preset("rig")
    assert gearsim.Config.from_toml(rig.to_toml()) == rig
    assert gearsim.Config.from_json(rig.to_json()) == rig
    assert gearsim.Config.from_dict(rig.to_dict()) == rig
    assert pickle.loads(pickle.dumps(rig)) == rig
    (tmp_path / "m.json").write_text(rig.to_json())
    assert gearsim.Config.from_file(tmp_path / "m.json") == rig
    changed = rig.copy().set("defects.0.size", 0.25).set("defects.0.kind", "crack")
    assert changed != rig and changed.get("defects.0.size") == 0.25
    assert changed == rig.with_overrides(["defects.0.size=0.25", "defects.0.kind=crack"])
    assert gearsim.Config.from_toml(changed.to_toml()) == changed
    assert rig.copy().set("defects.0.tooth", np.int64(3)).get("defects.0.tooth") == 3
    assert rig.get("defects.0.size") == 0.0  # copies are independent
    with pytest.raises(gearsim.ArgumentError):
        rig.get("gears.9.teeth")
    with pytest.raises(FileNotFoundError, match="reading"):
        gearsim.Config.from_file(tmp_path / "none.toml")
    with pytest.raises(gearsim.ConfigError, match=r"^in .*bad\.toml: invalid configuration"):
        (tmp_path / "bad.toml").write_text("[sim]\nt_end_s = 'x'\n")
        gearsim.Config.from_file(tmp_path / "bad.toml")
    warnings = gearsim.preset("paper").validate()
    cli = run_cli("simulate", "--t-end", "0.05").stderr.splitlines()
    assert warnings and set(warnings) <= set(cli), (warnings, cli)


def test_the_solver_runs_without_the_gil():
    """While one thread simulates, another runs Python: with the GIL held it could not."""
    ticks = 0
    done = threading.Event()
    result = {}

    def work():
        started = time.perf_counter()
        result["case"] = gearsim.simulate(t_end=1.0)
        result["s"] = time.perf_counter() - started
        done.set()

    t = threading.Thread(target=work)
    t.start()
    while not done.is_set():
        ticks += 1
    t.join()
    assert result["case"].steps == 100000
    # Tens of millions of ticks in the solver's run with the GIL free; a held GIL would
    # allow one switch interval (5 ms) at the start at most.
    assert ticks > 10000 * result["s"] / 0.01, (ticks, result["s"])


def test_ctrl_c_stops_a_run():
    timer = threading.Timer(0.3, _thread.interrupt_main)
    started = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        # 6 million steps: several seconds; samples every 100 steps, so little memory.
        gearsim.simulate(t_end=60.0, set={"sim.output_rate_hz": 1000})
    assert time.perf_counter() - started < 2.5
    timer.join()
