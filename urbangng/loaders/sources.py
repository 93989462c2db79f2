"""Where each building's dwellings and storeys came from: the data's own columns, or an estimate.

Counted once when the buildings are loaded, and said in every summary and report.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = [
    "BuildingSources",
    "building_sources",
]


@dataclass(frozen=True)
class BuildingSources:
    """Where a building layer's dwellings and storeys came from, summed up (:func:`building_sources`).

    Attributes
    ----------
    n : int
        Buildings.
    dwellings : dict
        ``dwellings_source`` -> buildings, the data's columns first.
    levels : dict
        ``levels_source`` -> buildings.
    assumed_levels : float, optional
        The storeys of the buildings whose storeys are ``"assumed"``.
    """

    n: int
    dwellings: dict[str, int]
    levels: dict[str, int]
    assumed_levels: float | None = None

    @property
    def dwellings_counted(self) -> dict[str, int]:
        """The data's dwelling columns -> the buildings each counts."""
        return {k: v for k, v in self.dwellings.items() if not _estimate(k)}

    @property
    def dwellings_estimated(self) -> dict[str, int]:
        """How dwellings were estimated -> buildings."""
        return {k: v for k, v in self.dwellings.items() if _estimate(k)}

    @property
    def n_estimated(self) -> int:
        """Buildings whose dwellings are not the data's count."""
        return sum(self.dwellings_estimated.values())

    @property
    def storeys_known(self) -> int:
        """Buildings whose storeys come from the data (a column, a height, their parts) or the caller."""
        return sum(v for k, v in self.levels.items() if k not in (ASSUMED, UNKNOWN))

    @property
    def floor_area_is_footprint(self) -> bool:
        """No building's storeys are known and one is assumed: every floor area is the footprint's area."""
        return self.storeys_known == 0 and self.assumed_levels in (None, 1.0)

    def dwellings_text(self) -> str:
        """``"from NB_LOGTS on 1,334 of 2,273 buildings; 939 without a count estimated: 812 by use, ..."``."""
        counted, estimated = self.dwellings_counted, self.dwellings_estimated
        how = ", ".join(f"{v:,} {_HOW.get(k, k)}" for k, v in estimated.items())
        if not counted:
            return f"estimated for all {self.n:,} buildings, as the data counts none: {how}"
        text = "from " + _froms(counted, self.n)
        if estimated:
            text += f"; {sum(estimated.values()):,} without a count estimated: {how}"
        return text

    def storeys_text(self) -> str:
        """``"from NB_ETAGES on 2,100, from HAUTEUR / 3 m on 50 of 2,273 buildings; 123 assumed (1)"``."""
        known = {k: v for k, v in self.levels.items() if k not in (ASSUMED, UNKNOWN)}
        text = "from " + _froms(known, self.n) if known else "none in the data"
        if self.levels.get(ASSUMED):
            text += (f"; {self.levels[ASSUMED]:,} assumed" + (f" ({self.assumed_levels:g})" if self.assumed_levels
                                                              is not None else ""))
        if self.levels.get(UNKNOWN):
            text += f"; {self.levels[UNKNOWN]:,} unknown"
        return text

    def sentence(self) -> str:
        """Both, in one line: ``"dwellings from ...; storeys from ..."``."""
        return f"dwellings {self.dwellings_text()}; storeys {self.storeys_text()}"

    def floor_area_caveat(self) -> str:
        """What a floor area of this layer is, where its storeys are not all known ("" when they are)."""
        if self.floor_area_is_footprint:
            return "the data gives no storeys, so the floor area is the buildings' footprint area"
        if not self.storeys_known:
            return (f"the data gives no storeys, so the floor area is the buildings' footprint area times the "
                    f"{self.assumed_levels:g} storeys assumed")
        missing = self.n - self.storeys_known
        if not missing:
            return ""
        assumed = f" ({self.assumed_levels:g})" if self.assumed_levels is not None else ""
        return (f"storeys known for {self.storeys_known:,} of {self.n:,} buildings; the other {missing:,} count "
                f"with the storeys assumed{assumed}")


#: What urbangng 0.1 wrote in ``dwellings_source`` for an estimate, before the ``"estimated: ..."`` words.
_EARLIER_ESTIMATES = ("building type", "floor area", "floor area, type unknown")


def _estimate(source: str) -> bool:
    return source.startswith("estimated") or source in _EARLIER_ESTIMATES


#: How an estimate was made, in a sentence.
_HOW = {"estimated: use": "by use", "estimated: floor area": "by floor area",
        "estimated: floor area, use unknown": "by floor area (use unknown)", "building type": "by use",
        "floor area": "by floor area", "floor area, type unknown": "by floor area (use unknown)"}


def _froms(counts: dict[str, int], n: int) -> str:
    """``"NB_ETAGES on 2,100, HAUTEUR / 3 m on 50 of 2,273 buildings"``, or ``"... on all 2,273 buildings"``."""
    if len(counts) == 1 and next(iter(counts.values())) == n:
        return f"{next(iter(counts))} on all {n:,} buildings"
    return ", from ".join(f"{k} on {v:,}" for k, v in counts.items()) + f" of {n:,} buildings"


def building_sources(layer: Any) -> BuildingSources | None:
    """Where ``layer``'s dwellings and storeys came from, or None for a layer not read by :func:`load_buildings`.

    Reads ``dwellings_source`` and ``levels_source``; a layer with only one of them counts the other as
    given by the data.
    """
    columns = getattr(layer, "columns", ())
    if "dwellings_source" not in columns and "levels_source" not in columns:
        return None
    n = len(layer)

    def counts(column: str, default: str) -> dict[str, int]:
        if column not in columns:
            return {default: n}
        found = layer[column].fillna(UNKNOWN).astype(str).value_counts()
        data = [k for k in found.index if not _estimate(k) and k not in (ASSUMED, UNKNOWN)]
        return {str(k): int(found[k]) for k in [*data, *(k for k in found.index if k not in data)]}

    assumed = None
    if "levels_source" in columns and "levels" in columns:
        values = layer.loc[layer["levels_source"] == ASSUMED, "levels"].dropna().unique()
        assumed = float(values[0]) if len(values) == 1 else None
    return BuildingSources(n, counts("dwellings_source", "dwellings"), counts("levels_source", "levels"), assumed)


#: The ``levels_source`` words that are not storeys from the data.
ASSUMED, UNKNOWN, GIVEN, PARTS = "assumed", "unknown", "given", "its parts"
