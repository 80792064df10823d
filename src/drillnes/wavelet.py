"""Morlet-wavelet time-frequency analysis: scalograms, ridges (instantaneous frequency), resonance captures.

The transform is computed in the frequency domain (one FFT of the signal, one inverse FFT per frequency) with
the analytic Morlet wavelet psi(t) = pi^(-1/4) exp(i w0 t) exp(-t^2 / 2), w0 = 6, whose Fourier transform is
the Gaussian pi^(-1/4) sqrt(2 pi) exp(-(w - w0)^2 / 2) on w > 0. drillnes normalises it in L1 (the modulus of a
pure tone of amplitude A is A at its frequency, on every scale), so the ridge of |W| sits exactly at the tone's
frequency: with the usual L2 normalisation the ridge is biased by about 1/(2 w0^2) = 1.4 %. A scale s
corresponds to the frequency f = w0 / (2 pi s). Edge effects: the cone of influence is the e-folding time of
the wavelet's power at an edge, sqrt(2) s (Torrence and Compo 1998).

PyWavelets' ``cwt`` with the complex Morlet ``cmorB-C`` computes the same transform (up to normalisation and
the wavelet's bandwidth parameter); ``benchmarks/bench_wavelet.py`` compares the two. drillnes uses its own
FFT transform because it is several times faster on long signals and gives an unbiased ridge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt
import scipy.fft as sfft

if TYPE_CHECKING:
    from .integrate import Trajectory

OMEGA0 = 6.0


@dataclass
class Scalogram:
    t: npt.NDArray[np.floating[Any]]  # s
    frequencies: npt.NDArray[np.float64]  # Hz, ascending
    modulus: npt.NDArray[np.float64]  # |W| (frequency, time), L1-normalised: a tone's amplitude
    coi: npt.NDArray[np.float64]  # s, cone of influence per frequency: affected where t < coi or t > T - coi
    # Hz, d arg(W) / dt / (2 pi): the instantaneous frequency seen at each scale
    phase_frequency: npt.NDArray[np.float64]

    def inside_coi(self, factor: float = 1.0) -> npt.NDArray[np.bool_]:
        """Boolean mask (frequency, time): True within ``factor`` times the cone of influence of an edge."""
        t = self.t - self.t[0]
        c = factor * self.coi[:, None]
        return cast(npt.NDArray[np.bool_], (t[None, :] < c) | (t[None, :] > t[-1] - c))

    def valid_along(self, f: npt.ArrayLike, factor: float = 1.0) -> npt.NDArray[np.bool_]:
        """For a curve f(t) (e.g. a ridge): True where it lies outside ``factor`` times the cone of influence."""
        i = np.clip(np.searchsorted(self.frequencies, f), 0, self.frequencies.size - 1)
        return ~self.inside_coi(factor)[i, np.arange(self.t.size)]


def choose_band(x: npt.NDArray[np.float64], dt: float, n_freq: int = 200) -> npt.NDArray[np.float64]:
    """Frequencies (Hz, log-spaced) for a signal: a decade and a half around its strongest spectral peak,
    within what the record length (at least ~3 cycles) and the sampling (a quarter of Nyquist) allow."""
    x = np.asarray(x, float) - np.mean(x)
    n = x.size
    spec = np.abs(np.fft.rfft(x * np.hanning(n))) ** 2
    f = np.fft.rfftfreq(n, dt)
    f_lo_allowed = 3.0 / (n * dt)
    f_hi_allowed = 0.25 / dt
    sel = (f >= f_lo_allowed) & (f <= f_hi_allowed)
    f_peak = (
        f[sel][np.argmax(spec[sel])] if np.any(sel) and np.max(spec[sel]) > 0 else np.sqrt(f_lo_allowed * f_hi_allowed)
    )
    lo = max(f_lo_allowed, f_peak / 8.0)
    hi = min(f_hi_allowed, f_peak * 6.0)
    return np.geomspace(lo, hi, n_freq)


def cwt(
    x: npt.ArrayLike, dt: float, frequencies: npt.ArrayLike | None = None, n_freq: int = 200, block: int = 25
) -> Scalogram:
    """Continuous Morlet transform of a uniformly sampled signal (mean removed, zero-padded to a fast length)."""
    x = np.asarray(x, float)
    if x.ndim != 1 or x.size < 8:
        raise ValueError("cwt needs a 1-D signal of at least 8 samples")
    if frequencies is None:
        frequencies = choose_band(x, dt, n_freq)
    freqs = np.sort(np.asarray(frequencies, float))
    n = x.size
    n_fft = sfft.next_fast_len(2 * n)
    # Single precision halves the cost; the modulus and the ridge need ~1e-4, far above its rounding.
    spectrum = sfft.fft(x - x.mean(), n_fft).astype(np.complex64)
    omega = (2 * np.pi * sfft.fftfreq(n_fft, dt)).astype(np.float32)
    scales = OMEGA0 / (2 * np.pi * freqs)
    out = np.empty((freqs.size, n))
    inst = np.empty((freqs.size, n))
    pos = omega > 0
    for a in range(0, freqs.size, block):
        s = scales[a : a + block, None]
        # L1 normalisation: a tone of amplitude A gives |W| = A at its frequency (factor 2 for the analytic
        # wavelet, which sees only the positive-frequency half of the tone).
        kernel = np.where(pos[None, :], 2.0 * np.exp(-0.5 * (s * omega[None, :] - OMEGA0) ** 2), 0.0)
        prod = spectrum[None, :] * kernel.astype(np.float32)
        w = sfft.ifft(prod, axis=1, workers=-1)[:, :n]
        dw = sfft.ifft(prod * (1j * omega[None, :]).astype(np.complex64), axis=1, workers=-1)[:, :n]  # dW/dt
        out[a : a + block] = np.abs(w)
        with np.errstate(divide="ignore", invalid="ignore"):
            inst[a : a + block] = np.imag(dw / w) / (2 * np.pi)
    coi = np.sqrt(2.0) * scales
    return Scalogram(np.arange(n) * dt, freqs, out, coi, inst)


def ridge(
    sg: Scalogram, exclude_coi: bool = True, method: str = "phase"
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Dominant instantaneous frequency over time. The ridge is the maximum of |W| over frequency at each
    instant (over the frequencies outside the cone of influence there, unless ``exclude_coi`` is False).
    ``method="phase"`` (default) reads the frequency off the phase derivative of W on the ridge, which does
    not depend on the frequency grid and follows fast chirps without the bias of the modulus maximum;
    ``method="modulus"`` uses the ridge's position, refined by a parabola through the three neighbouring bins
    in log-frequency. Returns (f [Hz], |W| on the ridge)."""
    m = np.where(sg.inside_coi(), 0.0, sg.modulus) if exclude_coi else sg.modulus
    i = np.argmax(m, axis=0)
    cols = np.arange(m.shape[1])
    logf = np.log(sg.frequencies)
    f = np.exp(logf[i])
    inner = (i > 0) & (i < m.shape[0] - 1)
    j = i[inner]
    c = cols[inner]
    y0, y1, y2 = m[j - 1, c], m[j, c], m[j + 1, c]
    den = y0 - 2 * y1 + y2
    shift = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den == 0, 1, den), 0.0)
    step = logf[1] - logf[0] if logf.size > 1 else 0.0
    f[inner] = np.exp(logf[j] + shift * step)
    amp = m[i, cols]
    if method == "phase":
        # Trust the phase derivative only near the ridge's own frequency (a non-sinusoidal signal's harmonics
        # make the phase jump where the modulus is small, e.g. in stick phases).
        fp = sg.phase_frequency[i, cols]
        ok = np.isfinite(fp) & (np.abs(fp / f - 1.0) < 0.1)
        f = np.where(ok, fp, f)
    elif method != "modulus":
        raise ValueError(f"unknown ridge method {method!r}")
    return f, amp


@dataclass(frozen=True)
class CaptureSettings:
    ratios: tuple[tuple[int, int], ...] = ((1, 1),)  # n:m locks looked for, f_nes / f_primary = n / m
    tolerance: float = 0.05  # relative
    min_duration: float = 5.0  # s
    min_amplitude: float = 0.05  # ridge modulus relative to the signal's largest, below which it is noise


def capture_intervals(
    t: npt.NDArray[np.float64],
    f_primary: npt.NDArray[np.float64],
    f_nes: npt.NDArray[np.float64],
    amp_primary: npt.NDArray[np.float64],
    amp_nes: npt.NDArray[np.float64],
    valid: npt.NDArray[np.bool_],
    settings: CaptureSettings = CaptureSettings(),
) -> list[dict[str, Any]]:
    """Intervals where the two instantaneous frequencies lock at n:m within the tolerance for at least
    ``min_duration``, both signals carrying energy (ridge modulus above ``min_amplitude`` of its maximum) and
    outside the cone of influence (``valid``). Returns a list of dicts (t_start, t_end, ratio)."""
    out: list[dict[str, Any]] = []
    strong = (
        (amp_primary > settings.min_amplitude * np.max(amp_primary))
        & (amp_nes > settings.min_amplitude * np.max(amp_nes))
        & valid
    )
    for n_, m_ in settings.ratios:
        target = n_ / m_
        locked = strong & (np.abs(f_nes / f_primary - target) <= settings.tolerance * target)
        edges = np.diff(np.concatenate([[0], locked.astype(int), [0]]))
        starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1
        for a, b in zip(starts, ends):
            if t[b] - t[a] >= settings.min_duration:
                out.append({"t_start": float(t[a]), "t_end": float(t[b]), "ratio": f"{n_}:{m_}"})
    return sorted(out, key=lambda c: c["t_start"])


def analyse(traj: Trajectory, n_freq: int = 200, capture: CaptureSettings = CaptureSettings()) -> dict[str, Any]:
    """Scalograms and ridges of the bit's speed (omega_l on the paper's rig)
    and, with an absorber, of the first absorber's speed omega_a, and the resonance-capture intervals. The
    trajectory must be sampled uniformly."""
    t = traj.t
    dt = float(t[1] - t[0])
    if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-12):
        raise ValueError("the wavelet analysis needs uniformly sampled trajectories")
    chain = traj.chain
    bit = traj.y[chain.bit_speed_index]
    freqs = choose_band(bit, dt, n_freq)
    sg_l = cwt(bit, dt, freqs)
    f_l, a_l = ridge(sg_l)
    out: dict[str, Any] = {"t": t, "scalogram_bit": sg_l, "f_bit": f_l, "amp_bit": a_l}
    valid = sg_l.valid_along(f_l)
    out["valid"] = valid
    if chain.absorbers:
        sg_a = cwt(traj.y[2 * chain.n_nodes], dt, freqs)  # omega_a[0] (state layout of drillnes.physics.chain)
        f_a, a_a = ridge(sg_a)
        out.update({"scalogram_absorber": sg_a, "f_absorber": f_a, "amp_absorber": a_a})
        out["capture_intervals"] = capture_intervals(t, f_l, f_a, a_l, a_a, valid, capture)
    else:
        out["capture_intervals"] = []
    out["capture_settings"] = capture
    return out
