"""The report map's background from the dashboard's vendored Natural Earth basemap
(frontend/vendor/basemap: world-atlas 1:50m TopoJSON and a populated-places table), so the PDF
and the trip page show the same coastlines, borders and towns, offline.

TopoJSON stores each shared line once (an arc, delta-encoded on a quantised grid); a coastline
or a border is an arc, so the map draws the arcs near the trip and never assembles polygons.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

COUNTRIES = "countries-50m.json"
PLACES = "places.json"


@functools.lru_cache(maxsize=2)
def _arcs(path: str) -> list[tuple[np.ndarray, np.ndarray, tuple[float, float, float, float]]]:
    topo = json.loads(Path(path).read_text(encoding="utf-8"))
    (sx, sy), (tx, ty) = topo["transform"]["scale"], topo["transform"]["translate"]
    out = []
    for arc in topo["arcs"]:
        q = np.cumsum(np.asarray(arc, float), axis=0)  # delta-encoded positions on the grid
        lon, lat = q[:, 0] * sx + tx, q[:, 1] * sy + ty
        out.append((lat, lon, (float(lat.min()), float(lat.max()), float(lon.min()), float(lon.max()))))
    return out


@functools.lru_cache(maxsize=2)
def _places(path: str) -> list:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def lines_near(basemap_dir: Path | None, lat_range: tuple[float, float], lon_range: tuple[float, float]) -> list:
    """[(lats, lons)] of the coastlines and borders that cross the box; [] without a basemap."""
    if basemap_dir is None or not (Path(basemap_dir) / COUNTRIES).exists():
        return []
    (la, lb), (oa, ob) = lat_range, lon_range
    return [
        (lat, lon)
        for lat, lon, (lat0, lat1, lon0, lon1) in _arcs(str(Path(basemap_dir) / COUNTRIES))
        if lat1 >= la and lat0 <= lb and lon1 >= oa and lon0 <= ob
    ]


def places_near(
    basemap_dir: Path | None, lat_range: tuple[float, float], lon_range: tuple[float, float], most: int = 12
) -> list[tuple[float, float, str]]:
    """The largest towns in the box, (lat, lon, name), largest first."""
    if basemap_dir is None or not (Path(basemap_dir) / PLACES).exists():
        return []
    (la, lb), (oa, ob) = lat_range, lon_range
    found = []
    for lon, lat, _population, name, _country in _places(str(Path(basemap_dir) / PLACES)):  # sorted by population
        if la <= lat <= lb and oa <= lon <= ob:
            found.append((lat, lon, name))
            if len(found) == most:
                break
    return found
