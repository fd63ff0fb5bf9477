#!/usr/bin/env python3
"""Independent numpy/scipy recomputation of gearsim's demodulation and tooth statistics (issue 35).

Usage: crosscheck_demod.py DIR

DIR holds what crates/gearsim-core/tests/demod_crosscheck.rs wrote: TSAs as little-endian f64
files, the Rust residual, envelope and phase of each, and manifest.json with the Rust values.
Everything is recomputed here from the TSA files following docs/features.md ("Tooth-resolved
indicators", "Demodulation"): the band by numpy's FFT, the analytic signal by
scipy.signal.hilbert, the phase by numpy.unwrap, kurtoses by scipy.stats.kurtosis. Exit status:
0 all agree, 1 a mismatch, 3 numpy/scipy not importable (the Rust test then skips unless
GEARSIM_REQUIRE_PY=1).
"""

import json
import math
import pathlib
import sys

try:
    import numpy as np
    from scipy import signal as sps
    from scipy import stats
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
    print(f"{status} {label:<44} rust {rust: .10g}  python {ref: .10g}  {kind} err {err:.3g} (tol {tol:g})")
    if not ok:
        FAILURES.append(label)


def load(path):
    return np.fromfile(path, dtype="<f8")


def residual(tsa, teeth, shaft_orders, other_orders):
    """The TSA less DC, shaft orders 1..S and every harmonic of each mesh order."""
    spec = np.fft.rfft(tsa)
    k = np.arange(len(spec))
    drop = (k == 0) | ((k >= 1) & (k <= shaft_orders))
    for order in [teeth, *other_orders]:
        drop |= (k >= order) & (k % order == 0)
    spec[drop] = 0
    return np.fft.irfft(spec, len(tsa))


def tooth_stats(r, teeth, offset):
    """Segment energies, max / median, robust z of the max, and where the log energy rises most."""
    m = len(r)
    tooth = np.mod(np.floor(np.arange(m) * teeth / m - offset).astype(np.int64), teeth)
    e = np.array([np.mean(r[tooth == t] ** 2) for t in range(teeth)])
    med = np.median(e)
    mad = np.median(np.abs(e - med)) * stats.norm.ppf(0.75) ** -1
    worst = int(np.argmax(e))
    # The rise: 0.6 ln E_t + 0.4 ln E_(t+1) less the mean ln E of the 3 teeth before, round the
    # gear; the first maximum (docs/features.md).
    log_e = np.log(np.maximum(e, 1e-12 * med))
    before = min(3, teeth - 2)
    rise = [
        0.6 * log_e[t] + 0.4 * log_e[(t + 1) % teeth]
        - np.mean([log_e[(t - k) % teeth] for k in range(1, before + 1)])
        for t in range(teeth)
    ]
    return e[worst] / med, (e[worst] - med) / mad, int(np.argmax(rise)) + 1


def demodulate(tsa, carrier, half_width, excluded):
    """Envelope and phase of the band carrier +- half_width (less `excluded`), via scipy."""
    m = len(tsa)
    spec = np.fft.rfft(tsa)
    k = np.arange(len(spec))
    keep = (np.abs(k - carrier) <= half_width) & ~np.isin(k, excluded) | (k == carrier)
    band = np.fft.irfft(np.where(keep, spec, 0), m)
    analytic = sps.hilbert(band)
    amplitude = np.abs(analytic)
    baseband = analytic * np.exp(-2j * np.pi * carrier * np.arange(m) / m)
    phase = np.unwrap(np.angle(baseband))
    # The winding over the revolution (whole turns) comes off as a ramp, then the mean.
    winding = phase[-1] + np.angle(np.exp(1j * (phase[0] - phase[-1]))) - phase[0]
    phase = phase - np.round(winding / (2 * np.pi)) * 2 * np.pi * np.arange(m) / m
    phase = phase - phase.mean()
    return amplitude, phase


def main():
    root = pathlib.Path(sys.argv[1])
    manifest = json.loads((root / "manifest.json").read_text())
    for e in manifest["tsas"]:
        name = e["name"]
        tsa = load(root / f"{name}__tsa.f64")
        amplitude, phase = demodulate(tsa, e["carrier"], e["half_width"], e["excluded"])
        rust_amp = load(root / f"{name}__amplitude.f64")
        rust_phase = load(root / f"{name}__phase.f64")
        scale = np.sqrt(np.mean(amplitude**2))
        check(f"{name} envelope (max abs err / rms)", np.max(np.abs(rust_amp - amplitude)) / scale, 0.0, 1e-9, "abs")
        check(f"{name} phase (max abs err) [rad]", np.max(np.abs(rust_phase - phase)), 0.0, 1e-9, "abs")
        check(f"{name} am_kurtosis", e["am_kurtosis"], stats.kurtosis(amplitude, fisher=False), 1e-9)
        check(f"{name} pm_kurtosis", e["pm_kurtosis"], stats.kurtosis(phase, fisher=False), 1e-9)
        check(f"{name} pm_peak_rad", e["pm_peak_rad"], np.max(np.abs(phase)), 1e-9)
        if name == "known":
            # The modulation the TSA was made with: envelope 1 + 0.3 cos th, phase 0.5 sin 3 th.
            # The +-9 band leaves out the lines at +-10 and beyond: J_4(0.5) = 1.6e-4 at +-12,
            # and J_3(0.5) = 2.6e-3 times the envelope's 0.15 at +-10: a few 1e-4 each.
            th = 2 * np.pi * np.arange(len(tsa)) / len(tsa)
            check("known envelope vs 1 + 0.3 cos th", np.max(np.abs(amplitude - (1 + 0.3 * np.cos(th)))), 0.0, 2e-3, "abs")
            check("known phase vs 0.5 sin 3th [rad]", np.max(np.abs(phase - 0.5 * np.sin(3 * th))), 0.0, 2e-3, "abs")
            continue
        r = residual(tsa, e["teeth"], e["shaft_orders"], e["other_mesh_orders"])
        rust_r = load(root / f"{name}__residual.f64")
        check(f"{name} residual (max abs err / rms)", np.max(np.abs(rust_r - r)) / np.sqrt(np.mean(r**2)), 0.0, 1e-9, "abs")
        ratio, z, worst = tooth_stats(r, e["teeth"], e["tooth_offset_pitches"])
        check(f"{name} tooth_energy_ratio", e["tooth_energy_ratio"], ratio, 1e-9)
        check(f"{name} tooth_z", e["tooth_z"], z, 1e-9)
        check(f"{name} worst_tooth", e["worst_tooth"], worst, 0.0, "abs")
    if FAILURES:
        print(f"{len(FAILURES)} mismatches: {', '.join(FAILURES)}")
        sys.exit(1)
    print("all demodulation and tooth statistics agree")


if __name__ == "__main__":
    main()
