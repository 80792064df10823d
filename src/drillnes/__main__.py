"""The ``drillnes`` command (also ``python -m drillnes``): sets up the process, then runs :mod:`drillnes.cli`.

Before numpy loads, it holds the BLAS libraries to one thread and refuses, in one line, an address-space limit
(``ulimit -v``) too small for drillnes: under one, the OpenBLAS that scipy bundles retries a failed allocation
without end while it loads (deaf to Ctrl-C and SIGTERM), and numba's compiler aborts.
"""

import os
import sys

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
    try:
        from .cli import main as run_command

        run_command()
    except KeyboardInterrupt:  # while it loads, before a command reports its own interruption
        from .interrupts import keep_exit_code

        print("drillnes: interrupted", file=sys.stderr)
        keep_exit_code()
        sys.exit(130)


if __name__ == "__main__":
    main()
