"""Morlet transform and ridges against synthetic signals and PyWavelets; resonance capture; energy transfer."""

import numpy as np
import pytest

from drillnes import preset, simulate
from drillnes.energy import energy_budget
from drillnes.steady import classify
from drillnes.wavelet import CaptureSettings, analyse, capture_intervals, cwt, ridge

DT = 0.01
T = np.arange(0, 400, DT)
FREQS = np.geomspace(0.05, 4.0, 200)


def test_linear_chirp_ridge():
    """A linear chirp over a decade (0.2 -> 2 Hz in 400 s): the ridge equals the instantaneous frequency
    within 1 % away from the cone of influence (outside twice its e-folding width)."""
    f_true = 0.2 + (1.8 / 400) * T
    x = np.cos(2 * np.pi * (0.2 * T + 0.5 * (1.8 / 400) * T**2))
    sg = cwt(x, DT, FREQS)
    f, amp = ridge(sg)
    ok = sg.valid_along(f_true, 2.0)
    assert ok.mean() > 0.8
    assert np.max(np.abs(f[ok] / f_true[ok] - 1)) < 0.01
    # L1 normalisation: the ridge modulus is the chirp's amplitude.
    assert np.median(amp[ok]) == pytest.approx(1.0, rel=0.01)


def test_two_tone_ridge_and_second_line():
    x = np.cos(2 * np.pi * 0.3 * T) + 0.5 * np.cos(2 * np.pi * 1.1 * T)
    sg = cwt(x, DT, FREQS)
    f, amp = ridge(sg)
    ok = sg.valid_along(np.full(T.size, 0.3), 2.0)
    assert np.max(np.abs(f[ok] / 0.3 - 1)) < 0.01
    # The weaker tone is a second line of |W| with modulus 0.5 at 1.1 Hz.
    i = np.argmin(np.abs(FREQS - 1.1))
    mid = slice(T.size // 4, 3 * T.size // 4)
    assert np.median(sg.modulus[i, mid]) == pytest.approx(0.5, rel=0.01)


def test_agrees_with_pywavelets_cmor():
    """PyWavelets' complex Morlet with the same wavelet (cmor2-w0/2pi), converted to the L1 normalisation,
    gives the same ridge."""
    import pywt  # PyWavelets is in the test extra: no skip

    x = np.cos(2 * np.pi * 0.3 * T[:20000]) + 0.4 * np.cos(2 * np.pi * 0.9 * T[:20000])
    freqs = np.geomspace(0.1, 2.0, 120)
    sg = cwt(x, DT, freqs)
    centre = 6.0 / (2 * np.pi)
    scales = centre / (freqs * DT)
    coef, _ = pywt.cwt(x, scales, f"cmor2.0-{centre}", sampling_period=DT, method="fft")
    l1 = np.abs(coef) / np.sqrt(scales)[:, None]
    mid = slice(5000, 15000)
    rows = np.argmax(sg.modulus[:, mid], axis=0)
    assert np.array_equal(np.argmax(l1[:, mid], axis=0), rows)
    # Along both tones' lines the two moduli differ by one constant factor (the wavelets' normalisations).
    for f0 in (0.3, 0.9):
        i = np.argmin(np.abs(freqs - f0))
        ratio = sg.modulus[i, mid] / l1[i, mid]
        assert np.std(ratio) / np.mean(ratio) < 1e-3
    i3, i9 = np.argmin(np.abs(freqs - 0.3)), np.argmin(np.abs(freqs - 0.9))
    assert (sg.modulus[i3, mid] / l1[i3, mid]).mean() == pytest.approx(
        (sg.modulus[i9, mid] / l1[i9, mid]).mean(), rel=0.02
    )


def test_limit_cycle_ridge_is_the_inverse_period():
    tr = simulate(preset(), 2.0, 400.0)
    period = classify(tr).period
    res = analyse(tr)
    tail = res["valid"] & (tr.t > 100)
    f = res["f_bit"][tail]
    assert np.median(f) * period == pytest.approx(1.0, abs=0.02)
    # Stick-slip is far from sinusoidal: a few instants at the stick transitions sit on harmonics.
    assert np.mean(np.abs(f * period - 1) < 0.02) > 0.95


@pytest.fixture(scope="module")
def set1_2v():
    tr = simulate(preset(nes="set1"), 2.0, 400.0, rtol=1e-11, atol=1e-13)
    return tr, analyse(tr)


def test_resonance_capture_in_the_transient_fig15(set1_2v):
    tr, res = set1_2v
    caps = res["capture_intervals"]
    assert caps, "no resonance capture found"
    # The capture lies in the transient, before the motion settles on the equilibrium.
    settle = classify(tr).tail_start
    assert any(c["t_end"] < 60.0 and c["t_end"] - c["t_start"] >= 5.0 for c in caps)
    assert all(c["t_start"] < settle for c in caps)


def test_capture_detection_on_synthetic_locking():
    t = np.arange(0, 100, 0.1)
    f1 = np.full(t.size, 0.2)
    f2 = np.where((t > 20) & (t < 50), 0.201, 0.35)
    amp = np.ones(t.size)
    caps = capture_intervals(t, f1, f2, amp, amp, np.ones(t.size, bool), CaptureSettings(min_duration=10))
    assert len(caps) == 1 and caps[0]["t_start"] == pytest.approx(20.1) and caps[0]["t_end"] == pytest.approx(49.9)
    short = capture_intervals(t, f1, f2, amp, amp, np.ones(t.size, bool), CaptureSettings(min_duration=40))
    assert short == []


def test_energy_transfer_balance_and_nes_share(set1_2v):
    tr, _ = set1_2v
    b = energy_budget(tr)
    assert b.relative_residual < 1e-6
    # The NES takes up energy relative to the lower disc in the transient and gives it to its dashpot: the
    # relative energy (relative motion + cubic spring) ends far below its transient peak.
    (nes,) = tr.model.absorbers
    e_rel = 0.5 * nes.J * (tr.y[4] - tr.y[2]) ** 2 + 0.25 * nes.k_nl * tr.y[3] ** 4
    assert e_rel[-1] < 1e-3 * e_rel.max()
    assert b.damper[-1] > 0 and 0 < b.nes_dissipated_share < 0.01
    transient = tr.t < 50
    assert np.max(np.diff(b.damper[transient])) > 100 * max(np.max(np.diff(b.damper[tr.t > 300])), 1e-300)
