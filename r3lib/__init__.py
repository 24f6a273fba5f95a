"""r3lib: the Manutec r3 robot and the optimal control methods of von Stryk and Schlemmer (1993)."""
from importlib.metadata import PackageNotFoundError, version

from .model import Robot

try:
    __version__ = version("r3lib")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "unknown"

__all__ = ["Robot", "__version__"]
