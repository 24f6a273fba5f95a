"""The version of r3lib (the installed package's metadata; results and benchmark sets record it)."""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("r3lib")
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0.0.0+unknown"
