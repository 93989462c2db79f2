"""Real city samples bundled with urbangng (see data_samples/NOTICE.md for licences)."""

from __future__ import annotations

from pathlib import Path

from urbangng._errors import ParameterError

__all__ = ["names", "describe", "get_path"]

_SAMPLES = {
    "bubenec": (
        "bubenec.gpkg",
        "Bubeneč, Prague: buildings, streets, plots (cadastral parcels), tessellation; "
        "momepy datasets (BSD-3), buildings © OpenStreetMap contributors (ODbL)",
    ),
}


def _sample_dir() -> Path:
    here = Path(__file__).resolve().parent
    # Installed wheel: urbangng/data_samples/; source checkout: ../data_samples/.
    for candidate in (here / "data_samples", here.parent / "data_samples"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError("the bundled data_samples folder is missing from this installation")


def names() -> list[str]:
    """Names of the bundled samples."""
    return sorted(_SAMPLES)


def describe(name: str) -> str:
    """One line on what a sample holds and where it comes from."""
    return _SAMPLES[_check(name)][1]


def get_path(name: str) -> Path:
    """Path of a bundled sample file.

    Examples
    --------
    >>> from urbangng import datasets
    >>> datasets.get_path("bubenec").name
    'bubenec.gpkg'
    """
    return _sample_dir() / _SAMPLES[_check(name)][0]


def _check(name: str) -> str:
    if name not in _SAMPLES:
        raise ParameterError(f"unknown sample {name!r}; available: {', '.join(names())}")
    return name
