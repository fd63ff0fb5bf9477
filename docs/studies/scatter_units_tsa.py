#!/usr/bin/env python3
"""The soft tooth's own signature under each deviation (issue 34, with scatter_units.py).

The features of `sweeps/rig-scatter-units.toml` say how much an indicator moves; this says
why. For a few units of each deviation set it simulates the `rig` (50 N m, 2 s, window from
0.5 s) healthy and with D on tooth 1 of gear 1 and of gear 3, takes the time-synchronous
average on the faulty gear's simulated hub angle, removes the regular orders (DC, shaft
orders 1-2, every mesh harmonic of both stages that is a whole order of the gear and its first
sidebands: the difference signal of FM4 and ER) and compares

    a  = d(healthy)                  the unit's own difference signal
    b  = d(D) - d(healthy)           the fault's signature in that unit
    b0 = the same on ideal gears     the fault's signature alone

through E = |b|^2 / |b0|^2 (energy of the signature against the ideal one), rho = the
correlation of b with b0 (does the tooth still ring the same way), C = 2 <a, b> / |b0|^2 (the
cross term: how much of the change of var(d) is the fault beating against the unit's own
deviations) and a2 = |a|^2 / |b0|^2. var(d(D)) - var(d(0)) = (E + C) |b0|^2.

    python3 docs/studies/scatter_units_tsa.py [--bin GEARSIM] [--units 6] [--size 0.2]

Each simulation's signals are read and deleted at once (33 MB each).
"""

import argparse
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

SETS = {
    "ideal": ["scatter.enabled=false"],
    "all": [],
    "pitch": ["scatter.cumulative_pitch_m=19.409e-6", "scatter.profile_m=0",
              "scatter.runout_m=0", "scatter.tooth_stiffness_cv=0"],
    "runout": ["scatter.single_pitch_m=0", "scatter.cumulative_pitch_m=0",
               "scatter.profile_m=0", "scatter.tooth_stiffness_cv=0"],
    "profile": ["scatter.single_pitch_m=0", "scatter.cumulative_pitch_m=0",
                "scatter.runout_m=0", "scatter.tooth_stiffness_cv=0"],
    "stiffness": ["scatter.single_pitch_m=0", "scatter.cumulative_pitch_m=0",
                  "scatter.profile_m=0", "scatter.runout_m=0"],
}
# Whole orders of each faulty gear that are mesh lines: gear 1 (30 teeth) sees mesh 1 at
# 30 h and mesh 2 at 45 h; gear 3 (30 teeth, 1.5 times gear 1) sees mesh 2 at 30 h and mesh 1
# at 20 h.
MESH_ORDERS = {"gear1": (30, 45), "gear3": (30, 20)}
SIGNALS = ["mesh1_te", "mesh2_te", "housing_accel_top"]
M = 4096


def simulate(binary, sets, unit, gear, size, tmp):
    out = Path(tmp) / "case"
    args = [binary, "simulate", "--preset", "rig", "--set", "load.torque_n_m=50",
            "--set", f"defects.0.gear={gear}", "--set", f"defects.0.size={size}",
            "--set", f"scatter.seed={unit}", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args, check=True, capture_output=True)
    d = pd.read_parquet(out / "signals.parquet",
                        columns=["t_s", "gear1_phi", "gear3_phi"] + SIGNALS)
    shutil.rmtree(out)
    return d[d["t_s"] >= 0.5]


def difference(d, gear, signal):
    """Difference signal of `signal`'s TSA on `gear`'s hub angle, M points per turn."""
    phi = d[f"{gear}_phi"].to_numpy()
    x = d[signal].to_numpy()
    sign = np.sign(phi[-1] - phi[0])
    phi = sign * phi
    turn0 = np.ceil(phi[0] / (2 * np.pi))
    turns = int(np.floor(phi[-1] / (2 * np.pi)) - turn0)
    grid = 2 * np.pi * (turn0 + np.arange(turns * M) / M)
    tsa = np.interp(grid, phi, x).reshape(turns, M).mean(axis=0)
    X = np.fft.rfft(tsa)
    keep = np.ones(len(X), bool)
    keep[0:3] = False
    for z in MESH_ORDERS[gear]:
        for c in range(z, len(X) + 1, z):
            keep[max(c - 1, 0):c + 2] = False
    return np.fft.irfft(np.where(keep, X, 0), n=M)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--bin", default="gearsim")
    p.add_argument("--units", type=int, default=6)
    p.add_argument("--size", type=float, default=0.2)
    a = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, sets in SETS.items():
            units = [1] if name == "ideal" else range(1, a.units + 1)
            for u in units:
                healthy = simulate(a.bin, sets, u, "gear1", 0.0, tmp)
                for gear in ("gear1", "gear3"):
                    faulty = simulate(a.bin, sets, u, gear, a.size, tmp)
                    for sig in SIGNALS:
                        d0 = difference(healthy, gear, sig)
                        d1 = difference(faulty, gear, sig)
                        rows.append(dict(set=name, unit=u, gear=gear, signal=sig, a=d0, b=d1 - d0))
    r = pd.DataFrame(rows)
    ideal = r[r["set"] == "ideal"].set_index(["gear", "signal"])["b"]
    out = []
    for _, row in r[r["set"] != "ideal"].iterrows():
        b0 = ideal.loc[(row["gear"], row["signal"])]
        e0 = np.sum(b0 ** 2)
        a_, b = row["a"], row["b"]
        out.append(dict(set=row["set"], unit=row["unit"], gear=row["gear"], signal=row["signal"],
                        E=np.sum(b ** 2) / e0,
                        rho=np.sum(b * b0) / np.sqrt(np.sum(b ** 2) * e0),
                        C=2 * np.sum(a_ * b) / e0,
                        a2=np.sum(a_ ** 2) / e0))
    o = pd.DataFrame(out)
    print(f"# D = {a.size}, units 1..{a.units}: median [min, max] over the units\n")
    print("| gear | signal | set | E = |b|^2/|b0|^2 | rho(b, b0) | C = 2<a,b>/|b0|^2 | |a|^2/|b0|^2 |")
    print("|---|---|---|---|---|---|---|")
    for (gear, sig), grp in o.groupby(["gear", "signal"], sort=False):
        for s in [k for k in SETS if k != "ideal"]:
            q = grp[grp["set"] == s]
            cell = lambda c: f"{q[c].median():.3g} [{q[c].min():.3g}, {q[c].max():.3g}]"
            print(f"| {gear} | {sig} | {s} | {cell('E')} | {cell('rho')} | {cell('C')} | {cell('a2')} |")


if __name__ == "__main__":
    main()
