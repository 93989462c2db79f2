"""The package's version, read from its installed metadata (as osmnx and momepy read theirs)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("urbangng")
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
