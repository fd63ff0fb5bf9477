"""examples/python_quickstart.py, the ten-line tour, runs and prints what it promises."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys

import pytest

from conftest import ROOT


@pytest.mark.skipif(
    any(importlib.util.find_spec(m) is None for m in ("torch", "sklearn", "pandas")),
    reason="the example needs torch, scikit-learn and pandas",
)
def test_the_quickstart_runs(tmp_path):
    p = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python_quickstart.py"), str(tmp_path / "ds")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert re.search(r"^Case\(t_end_s=0\.8, 24 signals x 80001 samples", out, re.M), out
    assert "SweepSummary(ran 24 cases (ok 24)" in out, out
    m = re.search(r"test units: accuracy (\d\.\d\d) \((\d+) cases\)", out)
    assert m and int(m.group(2)) > 0, out
    # 19 windows of 400 samples per train case (0.2 s at 20 kHz: 4000 samples, a window of 400
    # every 200), two accelerometers.
    m = re.search(r"one epoch: (\d+) windows of shape \(2, 400\)", out)
    assert m and int(m.group(1)) % 19 == 0 and int(m.group(1)) > 0, out
