"""Silencing what CasADi's C++ code prints (qpOASES's licence banner, the inputs of an
integrator that failed inside an MX function), so that stdout and stderr carry only r3lib's
own output (the CLI's JSON with ``--json -``, its progress lines, the notebooks' cells).
"""
from __future__ import annotations

import contextlib
import ctypes
import io
import os
import sys


@contextlib.contextmanager
def quiet_c_stdout(stderr: bool = False):
    """Silence stdout (and stderr if ``stderr``) meanwhile, at the C level and in Python
    (under IPython CasADi forwards C++ output to ``sys.stdout`` / ``sys.stderr``)."""
    fds = (1, 2) if stderr else (1,)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(io.StringIO()), \
                (contextlib.redirect_stderr(io.StringIO()) if stderr else contextlib.nullcontext()):
            for fd in fds:
                os.dup2(null.fileno(), fd)
            yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C stdio buffers still hold the banner when stdout is a pipe
        for fd, copy in zip(fds, saved):
            os.dup2(copy, fd)
            os.close(copy)
