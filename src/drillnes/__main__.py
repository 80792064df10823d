"""The ``drillnes`` command (also ``python -m drillnes``): sets up the process, then runs :mod:`drillnes.cli`.

Before numpy loads, it holds the BLAS libraries to one thread and refuses, in one line, an address-space limit
(``ulimit -v``) too small for drillnes: under one, the OpenBLAS that scipy bundles retries a failed allocation
without end while it loads (deaf to Ctrl-C and SIGTERM), and numba's compiler aborts. While the libraries load,
Ctrl-C waits for them (see :func:`_load_command_line`).
"""

import os
import signal
import sys
from collections.abc import Callable
from types import FrameType, ModuleType
from typing import NoReturn

#: The BLAS libraries' thread counts (OpenBLAS, OpenMP, MKL). The command line's linear algebra is small, and its
#: parallel work runs in processes; each BLAS thread would reserve buffers of its own (32 MiB of address space in
#: each of the two OpenBLAS copies, numpy's and scipy's).
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

#: The address space a command needs [MiB]: the interpreter with numpy, scipy and numba, and numba compiling the
#: kernels on a first run. Peaks measured with one BLAS thread: simulate 545 MiB compiling, 385 MiB with the
#: kernels cached; basins 610 MiB.
ADDRESS_SPACE_MIB = 768


def address_space_shortfall() -> str | None:
    """Why the address-space limit is too small for drillnes, or None when it is not (or there is none)."""
    try:
        import resource
    except ImportError:  # Windows: no such limit
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY or soft >= ADDRESS_SPACE_MIB * 2**20:
        return None
    return (
        f"out of memory: the address-space limit (ulimit -v) of {soft / 2**20:.0f} MiB is below the "
        f"~{ADDRESS_SPACE_MIB} MiB drillnes needs"
    )


def main() -> None:
    for name in BLAS_THREADS:
        os.environ.setdefault(name, "1")
    shortfall = address_space_shortfall()
    if shortfall:
        print(f"drillnes: error: {shortfall}", file=sys.stderr)
        sys.exit(2)
    from . import interrupts

    try:
        run_command = _load_command_line()
        run_command()
    except KeyboardInterrupt:  # while it loads, before a command reports its own interruption
        _interrupted(interrupts)
    except Exception:
        if _interruptions_while_loading:  # an import cut short by the third one fails with an ImportError
            _interrupted(interrupts)
        raise


#: How many times SIGINT arrived while the command line loaded.
_interruptions_while_loading = 0


def _load_command_line() -> Callable[[], None]:
    """Import the command line, with numpy, scipy and numba (a second or two). SIGINT is held back until the
    imports end: the C extension whose initialisation it cuts short (numba's) fails with an ImportError and a
    traceback. The third one still stops the loading at once, should it hang."""

    def hold(signum: int, frame: FrameType | None) -> None:
        global _interruptions_while_loading
        _interruptions_while_loading += 1
        if _interruptions_while_loading >= 3:
            signal.default_int_handler(signum, frame)

    watching = signal.getsignal(signal.SIGINT) is signal.default_int_handler  # not where it is ignored
    if watching:
        signal.signal(signal.SIGINT, hold)
    try:
        from .cli import main as run_command
    finally:
        if watching:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    if _interruptions_while_loading:
        raise KeyboardInterrupt
    return run_command


def _interrupted(interrupts: ModuleType) -> NoReturn:
    print("drillnes: interrupted", file=sys.stderr)
    interrupts.keep_exit_code()
    sys.exit(130)


if __name__ == "__main__":
    main()
