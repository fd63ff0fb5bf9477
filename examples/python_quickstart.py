#!/usr/bin/env python3
"""gearsim from Python in ten lines: a rig case, a small sweep, its dataset opened, a
scikit-learn classifier trained on a split by gearbox unit, one epoch of a torch DataLoader.

    pip install ./python scikit-learn torch     # once, from the repository
    python3 examples/python_quickstart.py [OUT]  # OUT: the dataset folder (default a temp dir)

The sweep: six units of the `rig` gearbox (their manufacturing scatter, `scatter_seed`), each
healthy and with tooth 1 of gear 1 at D = 0.8, two noise repeats, recorded by a 20 kHz DAQ;
0.8 s per case, about ten seconds on two cores. The split holds out whole units (`[split]
scheme = "unit"`), so no unit is on both sides.
"""

import sys
import tempfile

SPEC = """
name = "quickstart"
master_seed = 3
repeats = 2
[base]
preset = "rig"
set = { load_torque = 50.0 }
[sim]
t_end_s = 0.8
steady_start_s = 0.5
[sensor]
rate_hz = 20000
channels = [{ signals = "housing_accel_*", noise_rms = 0.5 }]
[features]
signals = ["housing_accel_*"]
[waveforms]
signals = ["housing_accel_top", "housing_accel_side"]
start_s = 0.55
duration_s = 0.2
window = { length_s = 0.02, hop_s = 0.01 }
[split]
scheme = "unit"
fractions = [0.5, 0.17, 0.33]
[[design]]
kind = "grid"
axes.scatter_seed = [1, 2, 3, 4, 5, 6]
axes.defect_size = [0.0, 0.8]
"""


def main(out):
    import gearsim, torch
    from sklearn.ensemble import RandomForestClassifier

    case = gearsim.simulate(preset="rig", t_end=0.8, set={"defects.0.size": 0.8, "load.torque_n_m": 50.0}, warn=False)
    print(case, "| housing_accel_top rms", round(case.features["housing_accel_top__rms"], 4), "m/s^2")
    print(gearsim.sweep(SPEC, out=out, progress=False))
    ds = gearsim.open(out)
    (x, y, _), (xt, yt, _) = ds.xy("healthy", split="train"), ds.xy("healthy", split="test")
    clf = RandomForestClassifier(n_estimators=200, random_state=0).fit(x, y)
    print(f"healthy vs D = 0.8, test units: accuracy {clf.score(xt, yt):.2f} ({len(yt)} cases)")
    loader = torch.utils.data.DataLoader(ds.torch_dataset(split="train", label="healthy"), batch_size=32, shuffle=True)
    seen = 0
    for xb, yb in loader:  # one epoch
        seen += len(xb)
    print(f"one epoch: {seen} windows of shape {tuple(xb.shape[1:])}, labels {yb.dtype}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="gearsim-quickstart-") + "/ds")
