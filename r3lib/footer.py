"""The footer of every chapter page: the software versions it ran with and its run time.

Importing this module starts the page's clock; :func:`footer` reads it.
"""
from __future__ import annotations

import platform
import time
from importlib.metadata import PackageNotFoundError, version

from IPython.display import Markdown

_START = time.perf_counter()

PACKAGES = ("casadi", "numpy", "scipy", "sympy", "r3lib")
"""The packages the footer names, after Python."""


def _version(package: str) -> str:
    try:
        return version(package)
    except PackageNotFoundError:
        return "not installed"


def versions() -> dict[str, str]:
    """Python's version and those of :data:`PACKAGES`."""
    return {"python": platform.python_version(), **{p: _version(p) for p in PACKAGES}}


def elapsed() -> float:
    """Seconds since this module was first imported (the start of the page)."""
    return time.perf_counter() - _START


def footer() -> Markdown:
    """One line for the end of a page: versions and the page's run time."""
    names = ", ".join(f"{name} {v}" for name, v in versions().items())
    return Markdown(f"*Computed with {names}; this page ran in {elapsed():.0f} s.*")
