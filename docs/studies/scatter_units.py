#!/usr/bin/env python3
"""Why grade-6 scatter moves a small defect unit by unit (issue 34).

Reads the dataset of `sweeps/rig-scatter-units.toml` and prints, for each indicator, how the
change a stiffness defect makes is distributed over the 20 units of each deviation set:

    python3 docs/studies/scatter_units.py DATASET_DIR [--full]

The change is baseline-aware: `x(D) - x(0)` of the same unit (same scatter seed, same set).
For each deviation set, fault gear, D and indicator:

* `med`, `p10`, `p90`: median and 10-90 % range of the change over the units;
* `sign`: share of units whose change has the sign the ideal gears' change has (at the same
  D; at D = 0.5 where the ideal change is zero or undefined);
* `>sd`: share of units whose change has that sign and exceeds `sd_h`, the standard deviation
  of the healthy values across the set's units (the spread a fleet-wide threshold sees);
* `det` = |med| / sd_h: detectability against the unit-to-unit spread of the healthy value;
* `cons` = |med| / sd(change): detectability against the unit-to-unit spread of the change
  (what is left when each unit is judged against its own healthy record).

Then, per deviation set, how far it reproduces the full scatter (`all`) unit by unit: every
scatter component draws from its own random stream, so unit u of the `pitch` set has exactly
the pitch deviations of unit u of `all` (gears 1 and 3; docs/model.md, "The draws") and the
correlation over the units of the change under one deviation with the change under all of
them says which deviation makes the unit-to-unit differences.
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd

SETS = ["ideal", "all", "pitch", "runout", "profile", "stiffness"]
# The tolerance each one-at-a-time set keeps (the others are set to 0 in the spec, so the
# kept one is the column the row leaves null).
KEPT = {
    "scatter.single_pitch_m": "pitch",
    "scatter.runout_m": "runout",
    "scatter.profile_m": "profile",
    "scatter.tooth_stiffness_cv": "stiffness",
}
SIGNALS = ["housing_accel_top", "mesh1_te", "mesh2_te"]
SHORT = {"housing_accel_top": "housing", "mesh1_te": "TE1", "mesh2_te": "TE2"}
MESH = {"gear1": "mesh1", "gear3": "mesh2"}  # the faulty gear drives this mesh
SIZES = [0.05, 0.1, 0.2, 0.3, 0.5]


def indicators(gear):
    """(label, column suffix) of the indicators read for a fault on `gear`."""
    m = MESH[gear]
    return [
        ("ER", "er"),
        ("FM0", "fm0"),
        ("FM4", "fm4"),
        ("NA4", "na4"),
        ("SI", f"{m}_si_driving"),
        ("GMF", f"{m}_h1_amp"),
        ("tooth_z", f"{gear}_tooth_z"),
        ("TER", f"{gear}_tooth_energy_ratio"),
        ("pm_peak", f"{gear}_{m}_pm_peak"),
        ("am_kurt", f"{gear}_{m}_am_kurtosis"),
    ]


def load(path):
    d = pd.read_parquet(Path(path) / "cases")
    d = d[d["status"] == "ok"].copy()

    def which(row):
        if row.get("scatter.enabled") is False or row.get("scatter.enabled") == 0:
            return "ideal"
        null = [k for k in KEPT if pd.isna(row.get(k))]
        if len(null) == len(KEPT):
            return "all"
        assert len(null) == 1, row
        return KEPT[null[0]]

    d["set"] = d.apply(which, axis=1)
    d["unit"] = d["scatter_seed"].fillna(0).astype(int)
    d["gear"] = d["defect_gear"].fillna("healthy")
    d["D"] = d["defect_size"].fillna(0.0)
    return d


def changes(d, col, sset, gear, D):
    """Per-unit healthy value and change x(D) - x(0), aligned on the unit."""
    s = d[d["set"] == sset]
    h = s[s["D"] == 0.0].set_index("unit")[col]
    f = s[(s["gear"] == gear) & (s["D"] == D)].set_index("unit")[col]
    units = h.index.intersection(f.index)
    return h.loc[units], (f.loc[units] - h.loc[units])


def ref_sign(d, col, gear, D):
    _, c = changes(d, col, "ideal", gear, D)
    v = c.iloc[0] if len(c) else np.nan
    if not np.isfinite(v) or v == 0.0:
        _, c = changes(d, col, "ideal", gear, 0.5)
        v = c.iloc[0] if len(c) else np.nan
    if not np.isfinite(v) or v == 0.0:
        _, c = changes(d, col, "all", gear, 0.5)
        v = np.nanmedian(c) if len(c) else np.nan
    return np.sign(v) if np.isfinite(v) else 1.0


def stats(d, col, sset, gear, D):
    h, c = changes(d, col, sset, gear, D)
    c = c[np.isfinite(c)]
    if len(c) == 0:
        return None
    sgn = ref_sign(d, col, gear, D)
    sd_h = np.nanstd(h, ddof=1) if len(h) > 1 else np.nan
    sd_c = np.nanstd(c, ddof=1) if len(c) > 1 else np.nan
    med = float(np.median(c))
    return {
        "n": len(c),
        "med": med,
        "p10": float(np.percentile(c, 10)),
        "p90": float(np.percentile(c, 90)),
        "sign": float(np.mean(np.sign(c) == sgn)),
        "exceed": float(np.mean((np.sign(c) == sgn) & (np.abs(c) > sd_h))) if sd_h > 0 else np.nan,
        "sd_h": sd_h,
        "sd_c": sd_c,
        "det": abs(med) / sd_h if sd_h > 0 else np.nan,
        "cons": abs(med) / sd_c if sd_c > 0 else np.nan,
        "healthy_med": float(np.nanmedian(h)),
    }


def g(v, digits=3):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "nan"
    return f"{v:.{digits}g}"


def pct(v):
    return "nan" if not np.isfinite(v) else f"{100 * v:.0f}"


def table(header, rows):
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print()


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    full = "--full" in sys.argv
    if len(args) != 1:
        sys.exit(__doc__)
    d = load(args[0])
    counts = d.groupby("set").size()
    units = d[d["set"] == "all"]["unit"].nunique()
    print(f"# {len(d)} ok cases; cases per set: {dict(counts)}; units per set: {units}\n")

    # 1. The ideal gears: what the defect does without scatter.
    print("## Ideal gears: x(0) and the change x(D) - x(0)\n")
    for gear in ("gear1", "gear3"):
        rows = []
        for sig in SIGNALS:
            for lab, suf in indicators(gear):
                col = f"{sig}__{suf}"
                h, _ = changes(d, col, "ideal", gear, 0.1)
                cs = [changes(d, col, "ideal", gear, D)[1] for D in SIZES]
                rows.append(
                    [SHORT[sig], lab, g(h.iloc[0] if len(h) else np.nan)]
                    + [g(c.iloc[0] if len(c) else np.nan) for c in cs]
                )
        print(f"### fault on {gear}\n")
        table(["signal", "indicator", "x(0)"] + [f"D={D}" for D in SIZES], rows)

    # 2. The distribution of the change over the units, per set and D.
    print("## Change over the units (each unit against its own healthy case)\n")
    for gear in ("gear1", "gear3"):
        for sig in SIGNALS:
            for lab, suf in indicators(gear):
                col = f"{sig}__{suf}"
                rows = []
                for sset in SETS[1:]:
                    for D in SIZES:
                        st = stats(d, col, sset, gear, D)
                        if st is None:
                            continue
                        rows.append(
                            [sset, str(D), g(st["healthy_med"]), g(st["sd_h"]), g(st["med"]),
                             f"{g(st['p10'])} .. {g(st['p90'])}", g(st["sd_c"]),
                             pct(st["sign"]), pct(st["exceed"]), g(st["det"], 2), g(st["cons"], 2)]
                        )
                if not full and lab not in ("ER", "FM4", "NA4", "SI", "tooth_z", "pm_peak"):
                    continue
                print(f"### {SHORT[sig]} {lab} (`{col}`), fault on {gear}\n")
                table(["set", "D", "healthy med", "sd_h", "med change", "p10 .. p90",
                       "sd change", "sign %", ">sd %", "det", "cons"], rows)

    # 3. Compact: detectability |median change| / sd_h per set, D = 0.1, 0.2, 0.5.
    print("## Detectability |median change| / sd(healthy), D = 0.1 / 0.2 / 0.5\n")
    picks = [("housing_accel_top", "ER"), ("housing_accel_top", "tooth_z"),
             ("housing_accel_top", "SI"), ("TE", "tooth_z"), ("TE", "ER")]
    for gear in ("gear1", "gear3"):
        rows = []
        for sset in SETS[1:]:
            r = [sset]
            for sig, lab in picks:
                if sig == "TE":
                    sig = "mesh1_te" if gear == "gear1" else "mesh2_te"
                suf = dict(indicators(gear))[lab]
                col = f"{sig}__{suf}"
                vals = []
                for D in (0.1, 0.2, 0.5):
                    st = stats(d, col, sset, gear, D)
                    vals.append(g(st["det"], 2) if st else "nan")
                r.append(" / ".join(vals))
            rows.append(r)
        print(f"### fault on {gear}\n")
        table(["set"] + [f"{SHORT.get(s, s)} {l}" for s, l in picks], rows)

    # 4. Which deviation makes the unit-to-unit differences: per set, the spread of the change
    #    relative to `all` and the correlation over units with `all`'s change.
    print("## Which deviation reproduces `all` unit by unit\n")
    print("sd ratio = sd over units of the change under the set / under `all`; r = Pearson "
          "correlation over the 20 units of the set's change with `all`'s; h: the same for the "
          "healthy value.\n")
    for gear in ("gear1", "gear3"):
        te = "mesh1_te" if gear == "gear1" else "mesh2_te"
        cols = [(f"housing_accel_top__{dict(indicators(gear))[l]}", f"housing {l}")
                for l in ("ER", "FM4", "SI", "tooth_z")]
        cols += [(f"{te}__{dict(indicators(gear))[l]}", f"{SHORT[te]} {l}")
                 for l in ("ER", "tooth_z")]
        rows = []
        for col, name in cols:
            for sset in SETS[2:]:
                r = [name, sset]
                hs, _ = changes(d, col, sset, gear, 0.2)
                ha, _ = changes(d, col, "all", gear, 0.2)
                u = hs.index.intersection(ha.index)
                hr = np.corrcoef(hs.loc[u], ha.loc[u])[0, 1] if len(u) > 2 else np.nan
                hsd = np.std(hs.loc[u], ddof=1) / np.std(ha.loc[u], ddof=1) if len(u) > 2 else np.nan
                r.append(f"{g(hsd, 2)} ({g(hr, 2)})")
                for D in (0.1, 0.2, 0.5):
                    _, cs = changes(d, col, sset, gear, D)
                    _, ca = changes(d, col, "all", gear, D)
                    u = cs.index.intersection(ca.index)
                    if len(u) < 3:
                        r.append("nan")
                        continue
                    a, b = cs.loc[u].to_numpy(), ca.loc[u].to_numpy()
                    ok = np.isfinite(a) & np.isfinite(b)
                    sdr = np.std(a[ok], ddof=1) / np.std(b[ok], ddof=1)
                    rr = np.corrcoef(a[ok], b[ok])[0, 1]
                    r.append(f"{g(sdr, 2)} ({g(rr, 2)})")
                rows.append(r)
        print(f"### fault on {gear}: sd ratio (r)\n")
        table(["indicator", "set", "healthy", "D=0.1", "D=0.2", "D=0.5"], rows)

    # 5. Which hides the fault: the healthy spread or the spread of the change?
    print("## `all`: healthy spread against the change and its spread\n")
    for gear in ("gear1", "gear3"):
        te = "mesh1_te" if gear == "gear1" else "mesh2_te"
        rows = []
        for sig in ("housing_accel_top", te):
            for lab, suf in indicators(gear):
                if lab in ("FM0", "GMF", "TER", "am_kurt"):
                    continue
                col = f"{sig}__{suf}"
                for D in (0.1, 0.2, 0.5):
                    st = stats(d, col, "all", gear, D)
                    ideal = changes(d, col, "ideal", gear, D)[1]
                    iv = ideal.iloc[0] if len(ideal) else np.nan
                    if st is None:
                        continue
                    rows.append([SHORT[sig], lab, str(D), g(st["sd_h"]), g(iv), g(st["med"]),
                                 g(st["sd_c"]), g(st["det"], 2), g(st["cons"], 2),
                                 pct(st["sign"]), pct(st["exceed"])])
        print(f"### fault on {gear}\n")
        table(["signal", "indicator", "D", "sd_h", "ideal change", "med change",
               "sd change", "det", "cons", "sign %", ">sd %"], rows)

    # 6. worst_tooth = the faulty tooth (1), share of units.
    print("## `<gear>_worst_tooth` = 1 (the faulty tooth), share of units\n")
    rows = []
    for gear in ("gear1", "gear3"):
        te = "mesh1_te" if gear == "gear1" else "mesh2_te"
        for sig in ("housing_accel_top", te):
            col = f"{sig}__{gear}_worst_tooth"
            for sset in SETS:
                s = d[(d["set"] == sset) & (d["gear"] == gear)]
                r = [gear, SHORT[sig], sset]
                for D in (0.1, 0.2, 0.3, 0.5):
                    v = s[s["D"] == D][col]
                    r.append(f"{int((v == 1).sum())}/{len(v)}")
                rows.append(r)
    table(["gear", "signal", "set", "D=0.1", "D=0.2", "D=0.3", "D=0.5"], rows)


if __name__ == "__main__":
    main()
