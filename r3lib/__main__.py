"""``python -m r3lib``: see :mod:`r3lib.cli`."""
import os

# The solvers factor dense systems of at most a few hundred unknowns (shooting Newton, IPOPT's
# MUMPS), where OpenBLAS threads only cost: on a loaded 2-core machine one 186 x 186 LU took
# 0.2 s instead of 1 ms.  Set before numpy is imported; an explicit setting is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .cli import main  # noqa: E402  (after the environment is set)

raise SystemExit(main())
