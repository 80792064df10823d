"""Benchmark: CWT of a 400 s signal at 100 Hz over 200 frequencies: drillnes' FFT Morlet vs PyWavelets.

Run by hand: python benchmarks/bench_wavelet.py
"""

import time

import numpy as np
import pywt

from drillnes import preset, simulate
from drillnes.wavelet import OMEGA0, cwt


def best(fn, reps=3):
    out = None
    t_best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        out = fn()
        t_best = min(t_best, time.perf_counter() - t)
    return t_best, out


def main():
    tr = simulate(preset(nes="set1"), 2.0, 400.0)
    x, dt = tr.y[2][:-1], 0.01
    freqs = np.geomspace(0.02, 1.0, 200)
    centre = OMEGA0 / (2 * np.pi)
    scales = centre / (freqs * dt)
    cwt(x[:1000], dt, freqs[:5])
    t_ours, sg = best(lambda: cwt(x, dt, freqs))
    t_fft, (coef, _) = best(lambda: pywt.cwt(x, scales, f"cmor2.0-{centre}", sampling_period=dt, method="fft"))
    t_conv, _ = best(lambda: pywt.cwt(x, scales, f"cmor2.0-{centre}", sampling_period=dt, method="conv"), reps=1)
    print(f"signal: omega_l, 400 s at 100 Hz ({x.size} samples), 200 frequencies 0.02-1 Hz")
    print(f"  drillnes FFT Morlet (modulus + phase derivative): {t_ours:.3f} s")
    print(f"  PyWavelets cwt cmor2-{centre:.4f}, method=fft:     {t_fft:.3f} s  ({t_fft / t_ours:.1f}x drillnes)")
    print(f"  PyWavelets cwt, method=conv:                      {t_conv:.3f} s  ({t_conv / t_ours:.1f}x drillnes)")
    rows = np.argmax(sg.modulus[:, 2000:30000], axis=0)
    rows_pywt = np.argmax((np.abs(coef) / np.sqrt(scales)[:, None])[:, 2000:30000], axis=0)
    print(f"  same ridge bin as PyWavelets (L1-converted) at {100 * np.mean(rows == rows_pywt):.1f} % of instants")
    print("Floor: under 1 s.")


if __name__ == "__main__":
    main()
