"""Fixtures of the gearsim package's tests: the repository, the ``gearsim`` binary they compare
against (``GEARSIM_BIN``, as crates/gearsim/tests/python_package.rs sets it; else the release
build in the repository's ``target/``), and a small dataset written by that binary.

Run from the repository root (``python3 -m pytest python/tests``): a Python started inside
``python/`` would import the package's sources instead of the installed package."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import List

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: A small study with everything a reader must handle: a grid crossed with a list (12 cases),
#: waveform windows at a sensor rate, diverging cases (the list's contact stiffness of 1e16:
#: six `diverged` rows without waveforms).
WINDOWED_SPEC = """\
name = "pytest-windows"
master_seed = 11
[base]
preset = "paper"
[sim]
t_end_s = 0.1
steady_start_s = 0.05
output_rate_hz = 20000
[features]
signals = ["defect_tooth_accel", "mesh1_force"]
[sensor]
rate_hz = 10000
[waveforms]
signals = ["defect_tooth_accel", "mesh1_force"]
start_s = 0.06
duration_s = 0.03
window = { length_s = 0.01, hop_s = 0.005 }
[[design]]
kind = "grid"
axes.defect_size = [0.0, 0.5, 0.8]
axes.defect_tooth = [1, 2]
[[design]]
kind = "list"
cases = [{ "meshes.0.hertz_k" = 1.5e10 }, { "meshes.0.hertz_k" = 1e16 }]
"""


def gearsim_bin() -> Path:
    env = os.environ.get("GEARSIM_BIN")
    path = Path(env) if env else ROOT / "target" / "release" / "gearsim"
    if not path.is_file():
        pytest.skip(f"no gearsim binary at {path} (cargo build --release -p gearsim, or set GEARSIM_BIN)")
    return path


def run_cli(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Runs the gearsim binary; returns the completed process (text output)."""
    p = subprocess.run([str(gearsim_bin()), *args], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"gearsim {' '.join(args)}: exit {p.returncode}\n{p.stderr}")
    return p


def cli_error(*args: str) -> str:
    """The error message the CLI prints for a command that must fail (exit 2)."""
    p = run_cli(*args, check=False)
    assert p.returncode == 2, (p.returncode, p.stderr)
    return p.stderr


@pytest.fixture(scope="session")
def cli_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """WINDOWED_SPEC run by the CLI (2 threads)."""
    d = tmp_path_factory.mktemp("cli")
    spec = d / "spec.toml"
    spec.write_text(WINDOWED_SPEC)
    out = d / "out"
    p = run_cli("sweep", str(spec), "--out", str(out), "--threads", "2", "--progress", "none", check=False)
    assert p.returncode == 1, p.stderr  # the diverging case makes the run "not ok"
    return out


def bits(a) -> List[int]:
    """The IEEE bit patterns of a float array (NaN-exact comparison)."""
    import numpy as np

    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64).tolist()


def spec_json(d: Path) -> dict:
    return json.loads((d / "_spec.json").read_text())
