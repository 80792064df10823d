"""Phrases that the captions of several stages share."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ...steady import SteadyState


def describe(steady: SteadyState) -> str:
    """One phrase for a classified steady state (:class:`drillnes.steady.SteadyState`)."""
    if steady.kind == "equilibrium":
        return (
            "an equilibrium with the lower disc stuck"
            if abs(steady.bit_max) < 1e-9
            else f"an equilibrium at omega_l = {steady.bit_max:.4g} rad/s"
        )
    if steady.kind == "periodic":
        kind = "stick-slip" if steady.stick_fraction > 0 else "slip-only"
        mult = "" if steady.multiplicity == 1 else f"period-{steady.multiplicity} "
        stuck = f", lower disc stuck {100 * steady.stick_fraction:.1f} % of it" if steady.stick_fraction > 0 else ""
        return f"a {mult}{kind} limit cycle (period {steady.period:.4f} s, omega_l up to {steady.bit_max:.3f} rad/s{stuck})"
    if steady.kind == "complex":
        return "bounded motion whose Poincare section never repeats (quasi-periodic or chaotic)"
    return "a transient that has not settled by the end of the run"


def difference(paper_value: float, ours: float) -> str:
    """How far a computed voltage lies from the paper's, in V and in per cent of the paper's."""
    return f"{ours - paper_value:+.3f} V ({100 * (ours - paper_value) / paper_value:+.1f} %)"
