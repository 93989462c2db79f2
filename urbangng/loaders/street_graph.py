"""Street graphs built from what a planner gives: an OSM extract, or a line layer.

An extract is read without a network connection; either is cleaned of 0-m
streets, repeated nodes and one-node ways before it becomes a graph.
"""

from __future__ import annotations

import ast
import bz2
import gzip
import logging
import re
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING, Any
from xml.sax.saxutils import quoteattr

import numpy as np
import pandas as pd

from urbangng._errors import DataError, InputFileError, ParameterError
from urbangng._support.feedback import warn
from urbangng.loaders.projection import declare_crs, require_metric_crs, to_metric

if TYPE_CHECKING:
    import geopandas as gpd
    import networkx as nx

log = logging.getLogger(__name__)


#: A street shorter than this (m) has no length: two nodes at one spot.
EMPTY_STREET_M = 0.01


def without_empty_streets(graph: nx.MultiDiGraph, given: nx.MultiDiGraph) -> nx.MultiDiGraph:
    """``graph`` without streets of no length; never the caller's ``given``.

    A street of no length between two nodes joins them (two nodes at one spot): they are merged into one,
    so whatever met through it still meets. One from a node back to itself is dropped.
    """
    import networkx as nx

    empty = [(u, v, k) for u, v, k, length in graph.edges(keys=True, data="length")
             if length is not None and float(length) < EMPTY_STREET_M]
    if not empty:
        return graph
    if graph is given:
        graph = graph.copy()
    graph.remove_edges_from(empty)
    merged = 0
    for u, v, _ in empty:
        if u != v and graph.has_node(u) and graph.has_node(v):
            nx.contracted_nodes(graph, u, v, self_loops=False, copy=False)
            merged += 1
    for node in [n for n in {n for u, v, _ in empty for n in (u, v)} if graph.has_node(n) and not graph.degree(n)]:
        graph.remove_node(node)
    log.info("removed %d street edges of no length (under %g m), merging the %d pairs of nodes they joined",
             len(empty), EMPTY_STREET_M, merged)
    return graph


def way_key(osmid: Any) -> str:
    """The OSM way(s) of a street, in an order both its directions share."""
    return ",".join(sorted(map(str, tag_values(osmid))))


# ------------------------------------------------------------ OSM reading
def _network_filter(network_type: str):
    """:data:`NETWORK_FILTERS` of ``network_type`` as a predicate on a way's tag dict."""
    conditions = [(key, re.compile(pattern)) for key, pattern in NETWORK_FILTERS[network_type]]

    def keep(tags: dict[str, str]) -> bool:
        if tags.get("highway") is None:
            return False
        for key, pattern in conditions:
            value = tags.get(key)
            if value is not None and pattern.search(value):
                return False
        return True

    return keep


def _read_extract(path: Path) -> tuple[dict[int, tuple[float, float]], list[tuple[int, list[int], dict]]]:
    """All node positions and every way with a highway tag."""
    if not path.exists():
        raise InputFileError(f"input file {str(path)!r} does not exist")
    name = path.name.lower()
    try:
        if name.endswith(".pbf"):
            return _read_pbf(path)
        opener = bz2.open if name.endswith(".bz2") else gzip.open if name.endswith(".gz") else open
        with opener(path, "rb") as fh:
            return _read_xml(fh)
    except (OSError, EOFError, ET.ParseError, RuntimeError, ValueError) as exc:
        raise InputFileError(f"cannot read {str(path)!r} as an OpenStreetMap extract: {exc}") from None


def _read_pbf(path: Path):
    import osmium

    nodes: dict[int, tuple[float, float]] = {}
    ways: list[tuple[int, list[int], dict]] = []
    for obj in osmium.FileProcessor(str(path), osmium.osm.NODE | osmium.osm.WAY):
        if obj.is_node():
            if obj.location.valid():
                nodes[obj.id] = (obj.location.lon, obj.location.lat)
        elif "highway" in obj.tags:
            ways.append((obj.id, [n.ref for n in obj.nodes], dict(obj.tags)))
    return nodes, ways


def _read_xml(fh):
    nodes: dict[int, tuple[float, float]] = {}
    ways: list[tuple[int, list[int], dict]] = []
    for _, elem in ET.iterparse(fh, events=("end",)):
        if elem.tag == "node":
            nodes[int(elem.get("id"))] = (float(elem.get("lon")), float(elem.get("lat")))
            elem.clear()
        elif elem.tag == "way":
            tags = {t.get("k"): t.get("v") for t in elem.iter("tag")}
            if "highway" in tags:
                ways.append((int(elem.get("id")), [int(nd.get("ref")) for nd in elem.iter("nd")], tags))
            elem.clear()
    return nodes, ways


def graph_from_extract(path: Path, network_type: str):
    """The street graph of an OSM extract: its ways of ``network_type``, cleaned, as osmnx builds a graph."""
    import osmnx as ox

    nodes, ways = _read_extract(path)
    keep = _network_filter(network_type)
    streets = [w for w in ways if keep(w[2])]
    if not streets:
        raise DataError(f"{str(path)!r} has no street for network_type={network_type!r} (no highway way kept)")
    same_spot = _coincident_nodes(nodes, {ref for _, refs, _ in streets for ref in refs if ref in nodes})
    pieces, trimmed, short = [], 0, 0
    for way_id, refs, tags in streets:
        # A clipped extract lacks the nodes beyond its border: keep the runs of
        # nodes it has, each as its own piece of the way.
        run: list[int] = []
        for ref in refs + [None]:
            if ref is not None and ref in nodes:
                ref = same_spot.get(ref, ref)
                if not run or run[-1] != ref:  # a node repeated in a row is one
                    run.append(ref)
                continue
            if ref is not None:
                trimmed += 1
            if len(run) >= 2:
                pieces.append((way_id, run, tags))
            elif run and ref is None and all(r in nodes for r in refs):
                short += 1  # the whole way is one node: a way of one node, or closed on itself with no length
            run = []
    if trimmed:
        log.info("trimmed %d way nodes missing from the extract", trimmed)
    if same_spot:
        log.info("merged %d street nodes into another at the very same spot", len(same_spot))
    if short:
        log.info("dropped %d ways with fewer than two distinct nodes (one node, or closed on itself)", short)
    if not pieces:
        raise DataError(f"{str(path)!r}: no street keeps two distinct nodes inside the extract")
    with tempfile.TemporaryDirectory() as tmp:
        xml_path = Path(tmp) / "streets.osm"
        _write_osm_xml(xml_path, nodes, pieces)
        graph = ox.graph_from_xml(xml_path, simplify=True, retain_all=True)
    log.info("read %d OSM ways with a highway tag (%d pieces) from %s", len(streets), len(pieces), path.name)
    return graph


def _coincident_nodes(nodes: dict[int, tuple[float, float]], used: set[int]) -> dict[int, int]:
    """Node id -> the id it merges into: of the street nodes at one exact spot, the smallest id stands for all."""
    by_spot: dict[tuple[float, float], int] = {}
    merged = {}
    for ref in sorted(used):
        spot = nodes[ref]
        if spot in by_spot:
            merged[ref] = by_spot[spot]
        else:
            by_spot[spot] = ref
    return merged


def _write_osm_xml(path: Path, nodes, pieces) -> None:
    """A minimal OSM XML file of the kept ways and their nodes, for osmnx."""
    used = sorted({ref for _, refs, _ in pieces for ref in refs})
    with path.open("w", encoding="utf-8") as out:
        out.write("<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6' generator='urbangng'>\n")
        for ref in used:
            lon, lat = nodes[ref]
            out.write(f'<node id="{ref}" lat="{lat!r}" lon="{lon!r}"/>\n')
        # Pieces of one way get distinct negative ids so osmnx keeps them apart.
        seen: dict[int, int] = {}
        next_id = -1
        for way_id, refs, tags in pieces:
            if way_id in seen:
                ident = next_id
                next_id -= 1
            else:
                ident = way_id
            seen[way_id] = ident
            out.write(f'<way id="{ident}">')
            out.write("".join(f'<nd ref="{r}"/>' for r in refs))
            out.write("".join(f"<tag k={quoteattr(k)} v={quoteattr(v)}/>" for k, v in tags.items()))
            out.write("</way>\n")
        out.write("</osm>\n")


# ------------------------------------------------------------ line layers
def graph_from_lines(lines: gpd.GeoDataFrame, network_type: str, crs: Any, assume_crs: Any,
                      check_crs: bool = True):
    """A two-way osmnx graph whose edges are the layer's lines (each street once)."""
    import geopandas as gpd
    import osmnx as ox
    import shapely

    auto = isinstance(crs, str) and crs == "auto"
    target = None if auto else require_metric_crs(crs)
    lines = declare_crs(lines, assume_crs=assume_crs, check_crs=check_crs, what="the line layer")
    lines = to_metric(lines, check_crs=False) if target is None else lines.to_crs(target)
    lines = lines.explode(index_parts=False, ignore_index=True)
    is_line = (lines.geometry.geom_type == "LineString") & ~lines.geometry.is_empty
    if (~is_line).any():
        log.info("skipped %d features of the line layer that are not lines", int((~is_line).sum()))
    lines = lines[is_line.to_numpy()].reset_index(drop=True)
    empty = shapely.length(np.asarray(lines.geometry.values)) < EMPTY_STREET_M
    if empty.any():
        log.info("dropped %d lines of no length (under %g m) from the line layer", int(empty.sum()), EMPTY_STREET_M)
        lines = lines[~empty].reset_index(drop=True)
    if network_type != "all":
        if "highway" not in lines.columns:
            raise ParameterError(
                f"network_type={network_type!r} needs a 'highway' column; this layer has: {list(lines.columns)}"
            )
        keep = _network_filter(network_type)
        tag_columns = [c for c in lines.columns if c != "geometry"]
        mask = [keep({k: str(v) for k, v in zip(tag_columns, row, strict=True) if v is not None and v == v})
                for row in lines[tag_columns].itertuples(index=False)]
        lines = lines[np.asarray(mask, bool)].reset_index(drop=True)
    if lines.empty:
        raise DataError(f"the line layer has no street for network_type={network_type!r}")
    repeated = _repeated_lines(lines)
    if repeated.any():
        warn(f"the line layer draws {int(repeated.sum()):,} of its {len(lines):,} lines twice, once each way (as an "
             "osmnx export of a street graph does) or twice the same way: each street is kept once, as one "
             "two-way street, and the repeats are dropped", logger=log)
        lines = lines[~repeated].reset_index(drop=True)
    geoms = np.asarray(lines.geometry.values)
    ends = np.column_stack([shapely.get_coordinates(shapely.get_point(geoms, 0)),
                            shapely.get_coordinates(shapely.get_point(geoms, -1))]).reshape(-1, 2)
    snapped = np.round(ends, 2)  # end points equal to the centimetre are one node
    unique, node_of = np.unique(snapped, axis=0, return_inverse=True)
    node_of = node_of.reshape(-1, 2)
    nodes = gpd.GeoDataFrame({"x": unique[:, 0], "y": unique[:, 1]}, geometry=shapely.points(unique),
                             crs=lines.crs)
    nodes.index.name = "osmid"
    # osmnx identifies a street by its osmid: here the line's row in the layer.
    attrs = lines.drop(columns="geometry").assign(osmid=np.arange(len(lines)))
    length = shapely.length(geoms)
    forward = gpd.GeoDataFrame(attrs.assign(u=node_of[:, 0], v=node_of[:, 1], key=0, length=length,
                                            oneway=False, reversed=False), geometry=geoms, crs=lines.crs)
    backward = gpd.GeoDataFrame(attrs.assign(u=node_of[:, 1], v=node_of[:, 0], key=1, length=length,
                                             oneway=False, reversed=True), geometry=shapely.reverse(geoms),
                                crs=lines.crs)
    edges = pd.concat([forward, backward], ignore_index=True)
    # Lines with the same two end points are parallel streets: number them apart.
    edges["key"] = edges.groupby(["u", "v"]).cumcount()
    edges = edges.set_index(["u", "v", "key"])
    if "highway" not in edges.columns:
        edges["highway"] = "unclassified"
    log.info("street network from %d lines: %d nodes", len(lines), len(nodes))
    return ox.graph_from_gdfs(nodes, edges, graph_attrs={"crs": lines.crs})


def _repeated_lines(lines: gpd.GeoDataFrame) -> np.ndarray:
    """True for each line that repeats an earlier one.

    A repeat has the same vertices to the centimetre, either way round, and
    (when the layer has an ``osmid`` column) the same OSM way(s).
    """
    import shapely

    geoms = np.asarray(lines.geometry.values)
    # Centimetres, as the nodes are snapped; normalize() puts a line and its reverse in one order.
    shape = shapely.to_wkb(shapely.normalize(shapely.transform(geoms, lambda xy: np.round(xy, 2))))
    key = pd.DataFrame({"shape": shape})
    if "osmid" in lines.columns:
        key["way"] = lines["osmid"].map(way_key).to_numpy()
    return key.duplicated().to_numpy()


#: The ways each ``network_type`` keeps: every way with a ``highway`` tag but
#: those where one of these keys has a value that the regular expression
#: matches (searched anywhere in the value, as Overpass's ``["key"!~"regex"]``
#: does; an absent key never matches). They are osmnx 2.x's own Overpass
#: filters (``osmnx._overpass._get_network_filter``, with its default
#: ``settings.default_access``, ``["access"!~"private"]``, in all but
#: ``"all"``), copied here (osmnx is MIT-licensed, (c) Geoff Boeing) so that an
#: extract gives the streets osmnx would download for the same network type.
NETWORK_FILTERS: dict[str, tuple[tuple[str, str], ...]] = {
    "all": (
        ("area", "yes"),
        ("highway", "abandoned|construction|no|planned|platform|proposed|raceway|razed|rest_area|services"),
    ),
    "drive": (
        ("area", "yes"),
        ("access", "private"),
        ("highway", "abandoned|bridleway|bus_guideway|construction|corridor|cycleway|elevator|escalator|footway|no|"
                    "path|pedestrian|planned|platform|proposed|raceway|razed|rest_area|service|services|steps|track"),
        ("motor_vehicle", "no"),
        ("motorcar", "no"),
        ("service", "alley|driveway|emergency_access|parking|parking_aisle|private"),
    ),
    "bike": (
        ("area", "yes"),
        ("access", "private"),
        ("highway", "abandoned|bus_guideway|construction|corridor|elevator|escalator|footway|motor|no|planned|"
                    "platform|proposed|raceway|razed|rest_area|services|steps"),
        ("bicycle", "no"),
        ("service", "private"),
    ),
    "walk": (
        ("area", "yes"),
        ("access", "private"),
        ("highway", "abandoned|bus_guideway|construction|cycleway|motor|no|planned|platform|proposed|raceway|razed|"
                    "rest_area|services"),
        ("foot", "no"),
        ("service", "private"),
        ("sidewalk", "separate"),
        ("sidewalk:both", "separate"),
        ("sidewalk:left", "separate"),
        ("sidewalk:right", "separate"),
    ),
}


NETWORK_TYPES = tuple(NETWORK_FILTERS)


# ------------------------------------------------------------ highway classes
def tag_values(value: Any) -> list[Any]:
    """The values of an OSM tag of a street, as a list.

    A list or tuple (osmnx merges the tags of the ways it joins into one edge)
    as it is; a list written as text (``"['30', '50']"``, as GeoPackage and
    GeoJSON exports of an osmnx graph store it) parsed, with
    :func:`ast.literal_eval` and only when it holds plain values; None or NaN
    as no value; anything else as its one value.

    Examples
    --------
    >>> tag_values("['30', '50']"), tag_values("[not a list"), tag_values(None)
    (['30', '50'], ['[not a list'], [])
    """
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, str):
        text = value.strip()
        if text.startswith("[") and text.endswith("]"):
            # How GeoPackage and GeoJSON exports of an osmnx graph store a list: "['path', 'residential']".
            try:
                parsed = ast.literal_eval(text)
            except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
                return [value]
            if isinstance(parsed, (list, tuple)) and all(isinstance(p, (str, int, float)) for p in parsed):
                return list(parsed)
        return [value]
    if value is None or (isinstance(value, float) and value != value):
        return []
    return [value]
