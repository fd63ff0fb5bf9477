#!/usr/bin/env python3
"""Independent numpy/scipy recomputation of gearsim features (test 6 of issue 3).

Usage: crosscheck_features.py DIR

DIR holds what crates/gearsim-core/tests/features_crosscheck.rs wrote: little-endian f64
signal files, the Rust amplitude spectra and TSAs, and manifest.json with the Rust features.
Everything is recomputed here from the signal files, following the definitions in
docs/features.md, and compared; each comparison is printed. Exit status: 0 all agree,
1 a mismatch, 3 numpy/scipy not importable (the Rust test then skips unless
GEARSIM_REQUIRE_PY=1).
"""

import json
import math
import pathlib
import sys

try:
    import numpy as np
    from scipy import interpolate, optimize, stats
    from scipy import signal as sps
except ImportError as exc:  # pragma: no cover - exercised only without the packages
    print(f"skipped: numpy/scipy not installed ({exc})")
    sys.exit(3)

FAILURES = []


def check(label, rust, ref, tol, kind="rel"):
    """Compares a Rust value with the reference; NaN equals NaN."""
    rust, ref = float(rust), float(ref)
    if math.isnan(rust) and math.isnan(ref):
        ok, err = True, 0.0
    elif kind == "rel":
        err = abs(rust - ref) / max(abs(ref), 1e-300)
        ok = err <= tol
    else:
        err = abs(rust - ref)
        ok = err <= tol
    status = "ok  " if ok else "FAIL"
    print(f"{status} {label:<42} rust {rust: .10g}  python {ref: .10g}  {kind} err {err:.3g} (tol {tol:g})")
    if not ok:
        FAILURES.append(label)


def load(path):
    return np.fromfile(path, dtype="<f8")


def smooth_len(n):
    """Largest 2^a 3^b 5^c <= n with c <= 2 (the documented full-length spectrum rule)."""
    candidates = (
        2**a * 3**b * 5**c
        for a in range(n.bit_length())
        for b in range(n.bit_length())
        for c in range(3)
    )
    return max(v for v in candidates if v <= n)


def catmull_rom(x, pos):
    i = np.floor(pos).astype(np.int64)
    f = pos - i
    p0, p1, p2, p3 = x[i - 1], x[i], x[i + 1], x[i + 2]
    return p1 + 0.5 * f * (p2 - p0 + f * (2 * p0 - 5 * p1 + 4 * p2 - p3 + f * (3 * (p1 - p2) + p3 - p0)))


def tsa_positions(theta, m, revolutions):
    """Fractional sample index of each TSA point: equal angle steps from the first whole turn."""
    two_pi = 2 * math.pi
    start = math.ceil(theta[1] / two_pi) * two_pi
    available = math.floor((theta[-2] - start) / two_pi)
    r = available if revolutions is None else revolutions
    targets = start + two_pi * np.arange(r * m) / m
    return np.interp(targets, theta, np.arange(len(theta), dtype=float)), r


def indicators(tsa, teeth, harmonics, shaft_orders, sidebands, regular_harmonics, other_orders):
    """FM0, FM4, NA4, ER from a TSA by zeroing order bins (docs/features.md): the regular
    mesh lines are the harmonics of this gear's mesh and of every other synchronous mesh."""
    m = len(tsa)
    spec = np.fft.rfft(tsa)
    k = np.arange(len(spec))
    mesh = np.zeros(len(k), dtype=bool)
    near = np.zeros(len(k), dtype=bool)
    for order in [teeth, *other_orders]:
        h_max = regular_harmonics if regular_harmonics is not None else len(k) // order + 1
        for h in range(1, h_max + 1):
            mesh |= k == h * order
            near |= np.abs(k - h * order) <= sidebands
    shaft = (k >= 1) & (k <= shaft_orders)
    regular = np.fft.irfft(np.where((k > 0) & (shaft | near), spec, 0), n=m)
    difference = tsa - tsa.mean() - regular
    residual = tsa - np.fft.irfft(np.where((k == 0) | shaft | mesh, spec, 0), n=m)
    amps = 2 * np.abs(spec[teeth * np.arange(1, harmonics + 1)]) / m
    rms = lambda v: math.sqrt(np.mean(v * v))
    return {
        "fm0": np.ptp(tsa) / amps.sum(),
        "fm4": stats.kurtosis(difference, fisher=False),
        "na4": stats.kurtosis(residual, fisher=False),
        "er": rms(difference) / rms(regular),
    }


def main(directory):
    d = pathlib.Path(directory)
    man = json.loads((d / "manifest.json").read_text())
    fs = man["sample_rate_hz"]
    theta = load(d / man["angle_file"])
    for sig in man["signals"]:
        name, feats = sig["name"], sig["features"]
        x = load(d / sig["file"])
        print(f"--- {name} ({len(x)} samples)")

        # Time domain: numpy/scipy population statistics.
        rms = math.sqrt(np.mean(x * x))
        check(f"{name} mean", feats["mean"], np.mean(x), 1e-9 * max(1.0, np.std(x)), "abs")
        check(f"{name} std", feats["std"], np.std(x), 1e-9)
        check(f"{name} rms", feats["rms"], rms, 1e-10)
        check(f"{name} peak", feats["peak"], np.max(np.abs(x)), 1e-15)
        check(f"{name} crest_factor", feats["crest_factor"], np.max(np.abs(x)) / rms, 1e-10)
        check(f"{name} kurtosis", feats["kurtosis"], stats.kurtosis(x, fisher=False), 1e-8)
        check(f"{name} skewness", feats["skewness"], stats.skew(x), 1e-7, "abs")

        # Spectrum: last smooth_len(N) samples, mean removed, periodic Hann, amplitude scaling.
        n = smooth_len(len(x))
        seg = x[-n:] - x[-n:].mean()
        w = sps.get_window("hann", n)  # periodic (fftbins=True) by default
        amp = np.abs(np.fft.rfft(seg * w)) * 2 / w.sum()
        amp[0] /= 2
        if n % 2 == 0:
            amp[-1] /= 2
        rust_amp = load(d / sig["spectrum_file"])
        err = np.max(np.abs(rust_amp - amp)) / np.max(amp)
        check(f"{name} amplitude spectrum (max rel to peak)", err, 0.0, 1e-10, "abs")
        df = fs / n
        # Peaks: local maxima of bins 2..len-2 (find_peaks on amp[1:] drops both ends),
        # greedy distance rule, top K by height.
        sep = max(man["peak_min_separation_hz"] / df, 3.0)
        idx, _ = sps.find_peaks(amp[1:], distance=sep)
        idx = idx + 1
        top = idx[np.argsort(-amp[idx], kind="stable")][: man["peaks"]]
        t = np.arange(n) / fs
        wx = seg * w
        for j, b in enumerate(top, start=1):
            f_rust, a_rust = feats[f"peak{j}_hz"], feats[f"peak{j}_amp"]
            # Same peak: the Rust estimate lies within half a bin of the python peak bin.
            check(f"{name} peak{j} bin", abs(f_rust / df - b), 0.0, 0.5 + 1e-9, "abs")
            if j > sig["tonal_peaks"]:
                continue  # a noise maximum: no tone for the DTFT search to find
            # Independent estimate: the maximum of |DTFT| of the windowed segment.
            res = optimize.minimize_scalar(
                lambda f: -abs(np.dot(wx, np.exp(-2j * np.pi * f * t))),
                bounds=((b - 1) * df, (b + 1) * df),
                method="bounded",
                options={"xatol": 1e-7 * df},
            )
            check(f"{name} peak{j}_hz (bins)", f_rust / df, res.x / df, 0.01, "abs")
            check(f"{name} peak{j}_amp", a_rust, -res.fun * 2 / w.sum(), 2e-3)

        # TSA: np.interp inverts the angle, Catmull-Rom resamples, revolutions are averaged.
        m, r_rust = sig["tsa_samples_per_rev"], sig["tsa_revolutions"]
        turns = abs(theta[-1] - theta[0]) / (2 * math.pi)
        m_py = max(16, 1 << (math.ceil((len(theta) - 1) / turns) - 1).bit_length())
        while m_py // 2 <= man["mesh_harmonics"] * man["teeth"] + man["tsa_sidebands"] + 1:
            m_py *= 2
        check(f"{name} tsa samples per rev", m, m_py, 0, "abs")
        pos, r = tsa_positions(theta, m, None)
        check(f"{name} tsa_revolutions", feats["tsa_revolutions"], r, 0, "abs")
        check(f"{name} tsa revolutions (building block)", r_rust, r, 0, "abs")
        tsa_py = catmull_rom(x, pos).reshape(r, m).mean(axis=0)
        tsa_rust = load(d / sig["tsa_file"])
        scale = np.max(np.abs(tsa_py))
        check(f"{name} tsa (max abs err / max |tsa|)", np.max(np.abs(tsa_rust - tsa_py)) / scale, 0.0, 1e-9, "abs")
        check(f"{name} tsa_rms", feats["tsa_rms"], math.sqrt(np.mean(tsa_py**2)), 1e-9)
        if sig["synchronous"]:
            # A different interpolator (not-a-knot cubic spline): for content locked to the
            # shaft the TSAs agree to interpolation accuracy. (On noise the two interpolators
            # differ near Nyquist, so the comparison would measure that, not the TSA.)
            spline = interpolate.CubicSpline(np.arange(len(x)), x)(pos).reshape(r, m).mean(axis=0)
            ac = tsa_py - tsa_py.mean()
            rel = math.sqrt(np.mean((tsa_rust - spline) ** 2)) / math.sqrt(np.mean(ac**2))
            check(f"{name} tsa vs cubic-spline tsa (rel rms)", rel, 0.0, 1e-3, "abs")
        gear_hz = turns / ((len(theta) - 1) / fs)
        other = sorted({
            round(o) for o in (me["driving_teeth"] * me["driving_shaft_hz"] / gear_hz for me in man["meshes"])
            if o >= 1 and abs(o - round(o)) < 0.01 and round(o) % man["teeth"] != 0
        })
        ind = indicators(
            tsa_py, man["teeth"], man["mesh_harmonics"], man["tsa_shaft_orders"], man["tsa_sidebands"],
            man["tsa_regular_harmonics"], other,
        )
        for key, value in ind.items():
            check(f"{name} {key}", feats[key], value, 1e-7)

    print(f"{len(FAILURES)} failed" if FAILURES else "all cross-checks agree")
    return 1 if FAILURES else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
