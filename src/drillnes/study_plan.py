"""What a study of one parameter computes (the ``study`` command): its rows, the paper's Tables 4-6 or the values
asked for, and the drive values at which a sweep of simulations confirms each row's X
(:func:`drillnes.study.study_row` computes a row)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import ParameterError
from .paper import TABLES_4_6

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    from .physics import Chain

#: The drive values [V] of the brute-force check of the paper's rows: 0.3 to 4.2 V by 0.1 V.
PAPER_DRIVE_VALUES = (0.3, 4.2, 0.1)
#: The number of drive values of the brute-force check of other rows, over the span of criterion 2.
DRIVE_VALUES = 40


@dataclass(frozen=True, kw_only=True)
class StudyEntry:
    """A row to compute: ``parameter`` set to ``parameter_value``; a row of the paper's Tables 4-6 also carries
    its share of Table 3's value (``share``) and the paper's X (``x_paper``)."""

    parameter: str
    parameter_value: float
    share: str | None = None
    x_paper: float | None = None


@dataclass(frozen=True, kw_only=True)
class StudyPlan:
    """The rows of a study and the drive values of their brute-force check (None: no check)."""

    entries: tuple[StudyEntry, ...]
    drive_values: npt.NDArray[np.float64] | None


def study_plan(model: Chain, parameter: str, parameter_values: list[float] | None, brute_force: bool) -> StudyPlan:
    """The study of ``parameter`` on ``model``: with ``parameter_values``, those values of any parameter (a name
    or a path), checked by brute force over the span of criterion 2; without, the paper's Tables 4-6 of
    ``parameter`` (``k_nl``, ``J_add``, ``c_a``, or ``all`` of them), checked over the paper's voltages."""
    import numpy as np

    from .study import study_ranges

    if parameter_values is not None:
        model.parameter(parameter)  # a bad path fails before any work
        entries = tuple(StudyEntry(parameter=parameter, parameter_value=v) for v in parameter_values)
        span = study_ranges(model).criterion2
        drive_values = np.linspace(*span, DRIVE_VALUES) if brute_force else None
        return StudyPlan(entries=entries, drive_values=drive_values)
    parameters = list(TABLES_4_6) if parameter == "all" else [parameter]
    for p in parameters:
        if p not in TABLES_4_6:
            raise ParameterError(f"--param must be k_nl, J_add, c_a or all (or give --values), got {p!r}")
    entries = tuple(
        StudyEntry(parameter=p, parameter_value=v, share=share, x_paper=x)
        for p in parameters
        for v, share, x in TABLES_4_6[p]
    )
    start, end, step = PAPER_DRIVE_VALUES
    drive_values = np.round(np.arange(start, end + 1e-4, step), 10) if brute_force else None
    return StudyPlan(entries=entries, drive_values=drive_values)
