"""The run loop around the compiled kernel: integrate to the end or to the next pause, enlarging the event and
monitor buffers whenever they fill, so that a caller sees only the statuses it acts on (DONE, PAUSED, a
failure). Compiled loops (a batch of runs, a rule judging its pauses) call it compiled; Python calls its
Python form (``run.py_func``), whose kernel calls hand back scalars (arrays only where the buffers grew), so an
interruption can land anywhere in it. The kernel is called with the same cursors either way, so a run takes the
same steps.
"""

from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from ..physics.chain import IP_N_CONTACTS
from . import kernel as K

# The fields of the buffers as run() hands them back, rebuilt by the caller (Buffers(*fields)): a plain tuple,
# as kernel.CursorFields and for the same reason.
BufferFields = tuple[npt.NDArray[Any], ...]


@njit(cache=True)
def run(
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: K.KernelSettings,
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    t_end: float,
    t_pause: float,
    cur: K.Cursor,
    b: K.Buffers,
) -> tuple[int, K.CursorFields, BufferFields]:
    """:func:`kernel.integrate` from the cursor ``cur`` to ``t_end`` or to the first step ending at or after
    ``t_pause``, called again on enlarged buffers (:func:`kernel.grown`) each time they are full. Returns
    (status, the cursor's fields, the buffers' fields); the status is never BUFFER_FULL."""
    n_contacts = ipar[IP_N_CONTACTS]
    while True:
        status, fields = K.integrate(fpar, ipar, s, x, modes, t_end, t_pause, cur, b)
        cur = K.Cursor(*fields)
        if status != K.BUFFER_FULL:
            break
        b = K.Buffers(*K.grown(b, cur, n_contacts))
    buffer_fields = (
        b.t_eval,
        b.out_y,
        b.out_modes,
        b.ev_t,
        b.ev_contact,
        b.ev_from,
        b.ev_to,
        b.ev_x,
        b.ev_flag,
        b.ev_cos,
        b.mon_t,
        b.mon_kind,
        b.mon_x,
        b.counters,
    )
    return status, fields, buffer_fields
