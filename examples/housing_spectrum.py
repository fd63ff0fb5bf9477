"""Healthy and faulty housing spectra of the loaded `rig` gearbox, as an SVG (no plotting library
needed): the amplitude spectrum of `housing_accel_top` over the steady state of two
`gearsim simulate --out` runs.

    gearsim simulate --preset rig --set load.torque_n_m=50 --set defects.0.size=0 --t-end 3 --out H
    gearsim simulate --preset rig --set load.torque_n_m=50 --set defects.0.size=0.5 --t-end 3 --out F
    python3 examples/housing_spectrum.py H F docs/figures/housing-spectrum-rig.svg
"""

import sys

import numpy as np
import pyarrow.parquet as pq

SIGNAL = "housing_accel_top"
STEADY_S = 0.5
F_MAX_HZ = 10_000.0


def spectrum(case_dir):
    t = pq.read_table(f"{case_dir}/signals.parquet")
    time = t.column("t_s").to_numpy()
    x = t.column(SIGNAL).to_numpy()[time >= STEADY_S]
    fs = 1.0 / (time[1] - time[0])
    w = np.hanning(len(x))
    amp = 2.0 * np.abs(np.fft.rfft((x - x.mean()) * w)) / w.sum()
    f = np.fft.rfftfreq(len(x), 1.0 / fs)
    keep = f <= F_MAX_HZ
    return f[keep], amp[keep]


def svg(curves, path):
    width, height, left, bottom, top, right = 900, 420, 70, 50, 20, 20
    lo, hi = -4.0, 2.0  # log10 of the amplitude in m/s^2
    def xy(f, a):
        x = left + (width - left - right) * f / F_MAX_HZ
        y = top + (height - top - bottom) * (hi - np.clip(np.log10(np.maximum(a, 1e-12)), lo, hi)) / (hi - lo)
        return x, y
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="12">',
           f'<rect width="{width}" height="{height}" fill="white"/>']
    for k in range(0, 11):
        x, _ = xy(k * 1000.0, 1.0)
        out.append(f'<line x1="{x:.1f}" y1="{top}" x2="{x:.1f}" y2="{height - bottom}" stroke="#eee"/>')
        out.append(f'<text x="{x:.1f}" y="{height - bottom + 16}" text-anchor="middle">{k}</text>')
    for e in range(int(lo), int(hi) + 1):
        _, y = xy(0.0, 10.0 ** e)
        out.append(f'<line x1="{left}" y1="{y:.1f}" x2="{width - right}" y2="{y:.1f}" stroke="#eee"/>')
        out.append(f'<text x="{left - 6}" y="{y + 4:.1f}" text-anchor="end">1e{e}</text>')
    out.append(f'<text x="{(left + width - right) / 2}" y="{height - 12}" text-anchor="middle">frequency (kHz)</text>')
    out.append(f'<text x="16" y="{(top + height - bottom) / 2}" transform="rotate(-90 16 {(top + height - bottom) / 2})" text-anchor="middle">{SIGNAL} amplitude (m/s^2)</text>')
    for i, (label, colour, f, a) in enumerate(curves):
        # One point per pixel column: the largest amplitude in it (peaks stay visible).
        cols = {}
        for fi, ai in zip(f, a):
            x, y = xy(fi, ai)
            c = int(x)
            if c not in cols or y < cols[c][1]:
                cols[c] = (x, y)
        pts = " ".join(f"{x:.1f},{y:.1f}" for x, y in (cols[c] for c in sorted(cols)))
        out.append(f'<polyline fill="none" stroke="{colour}" stroke-width="1" points="{pts}"/>')
        out.append(f'<text x="{width - right - 10}" y="{top + 16 + 16 * i}" text-anchor="end" fill="{colour}">{label}</text>')
    out.append("</svg>")
    with open(path, "w") as fh:
        fh.write("\n".join(out))


def main():
    healthy, faulty, path = sys.argv[1:4]
    fh, ah = spectrum(healthy)
    ff, af = spectrum(faulty)
    svg([("healthy (D = 0)", "#1f77b4", fh, ah), ("tooth 1 of gear 1, D = 0.5", "#d62728", ff, af)], path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
