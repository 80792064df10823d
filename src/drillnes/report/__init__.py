"""``drillnes reproduce``: every figure and table of the paper, computed again, into an HTML report.

Each stage (:mod:`drillnes.report.stages`, one module each) computes its results through the library
(simulations, continuation, basins, wavelets, criteria), draws its figures and returns its entries of
``results.json`` and its sections of the page. Every caption that states a result is written from the results
of this run: if a number changes, the sentence changes with it, and a claim the results do not support is not
made. :mod:`drillnes.report.pipeline` runs the stages in order and :mod:`drillnes.report.render` writes the page.

Results are cached in ``OUT/cache`` under a key made of the stage, its inputs (the models among them), the
profile, a hash of drillnes's own source and the versions of the numerical libraries, so a rerun reuses only
what the same code computed from the same inputs (:mod:`drillnes.report.cache`). An entry that cannot be read is
computed again, with a warning. A stage that fails is marked in the report with its error; the others are kept,
and :func:`reproduce` reports the failure (``results["failed_stages"]``) so the command exits non-zero.
"""

from .cache import CACHE_MARKER, Cache, source_hash
from .output import check_report_directory
from .pipeline import reproduce
from .profiles import (
    DESIGN_MAX_MASS_RATIO,
    DESIGN_SEED,
    PROFILES,
    ROBUST_DROP_PP,
    ROBUST_REL_STD,
    ROBUST_SEED,
    Profile,
)
from .stage import Section, StageSkipped
from .stages.diagrams import complete_diagram, fig8_story
from .stages.phrases import describe
from .stages.tables_4_6 import table_4_6_row

__all__ = [
    "CACHE_MARKER",
    "DESIGN_MAX_MASS_RATIO",
    "DESIGN_SEED",
    "PROFILES",
    "ROBUST_DROP_PP",
    "ROBUST_REL_STD",
    "ROBUST_SEED",
    "Cache",
    "Profile",
    "Section",
    "StageSkipped",
    "check_report_directory",
    "complete_diagram",
    "describe",
    "fig8_story",
    "reproduce",
    "source_hash",
    "table_4_6_row",
]
