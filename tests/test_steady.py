"""Steady-state classes beyond equilibrium and cycle: "unsettled" (the transient has not ended) and "complex"
(bounded, non-repeating Poincare section)."""

import numpy as np
import pytest

from drillnes import preset, simulate
from drillnes.steady import COMPLEX_MIN_CROSSINGS, classify, classify_unrecurring


def test_unsettled_run_settles_when_run_longer():
    # A point of the 1.65 V set-1 basin whose transient outlasts 200 s: called unsettled there, and a run twice
    # as long from the same state ends on the stable 4.445 s stick-slip cycle.
    m = preset(nes="set1")
    x0 = [0.8965517241379306, 0.0, 4.827586206896552, 0.0, 0.0]
    short = classify(simulate(m, 1.65, 200.0, x0), tail=50.0)
    assert short.kind == "unsettled"
    long = classify(simulate(m, 1.65, 400.0, x0), tail=100.0)
    # The cycle it ends on is the one a run from another basin point settles on (independent check).
    reference = classify(simulate(m, 1.65, 1000.0, [-0.7586206896551726, 0.0, 8.620689655172415, 0.0, 0.0]))
    assert reference.kind == "periodic"
    assert long.kind == "periodic" and long.period == pytest.approx(reference.period, rel=1e-6)


def test_quasi_periodic_section_is_complex():
    # Section points on an invariant circle, rotated by an irrational (golden) angle: a torus's Poincare
    # section, which never repeats and does not converge.
    k = np.arange(3 * COMPLEX_MIN_CROSSINGS)
    phase = 2 * np.pi * k * (np.sqrt(5) - 1) / 2
    xs = np.column_stack([np.cos(phase), np.sin(phase), 0.3 * np.cos(2 * phase)])
    samples = np.vstack(
        [np.cos(np.linspace(0, 50, 500)), np.sin(np.linspace(0, 50, 500)), 0.3 * np.cos(np.linspace(0, 100, 500))]
    )
    assert classify_unrecurring(xs, samples) == "complex"
    # The same circle with a spiral onto a cycle (radius shrinking geometrically): still converging.
    r = 0.9**k
    assert classify_unrecurring(xs * r[:, None], samples) == "unsettled"
    # A state drifting through the section (a creeping NES twist): not settled.
    drift = xs.copy()
    drift[:, 2] = 0.01 * k
    assert classify_unrecurring(drift, samples) == "unsettled"
    # Too few crossings to judge recurrence.
    assert classify_unrecurring(xs[: COMPLEX_MIN_CROSSINGS - 1], samples) == "unsettled"
