"""``python -m drillnes.cli``: the command line, without the process set-up of :mod:`drillnes.__main__`."""

import sys

from . import main

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())  # type: ignore[func-returns-value]  # main() returns None: sys.exit(None) exits with 0
