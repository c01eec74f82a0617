"""The trip map's 1:50m level in tiles (frontend/vendor/basemap/cut_tiles.mjs): the vendored
tiles are exactly what the builder cuts from the vendored level today (so they cannot drift from
it), and each tile keeps what the map needs: its land and coast inside the tile grown by the
margin, its places inside the tile, the index naming every tile with its points."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

BASEMAP = Path(__file__).resolve().parents[2] / "frontend" / "vendor" / "basemap"
TILES = BASEMAP / "cut"
MARGIN_DEG = 0.02


@pytest.fixture(scope="module")
def index() -> dict:
    return json.loads((TILES / "index.json").read_text())


def test_the_vendored_tiles_are_what_the_builder_cuts(tmp_path):
    if shutil.which("node") is None:
        pytest.skip("node missing")
    run = subprocess.run(
        ["node", "--experimental-detect-module", str(BASEMAP / "cut_tiles.mjs"), str(tmp_path / "cut")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    built = {p.name: p.read_bytes() for p in (tmp_path / "cut").iterdir()}
    vendored = {p.name: p.read_bytes() for p in TILES.iterdir()}
    assert sorted(built) == sorted(vendored)
    assert [name for name in built if built[name] != vendored[name]] == []


def test_each_tile_holds_its_part_of_the_world_quantised(index):
    d = index["tile_deg"]
    assert sorted(p.stem for p in TILES.glob("*_*.json")) == sorted(index["tiles"])
    total = 0
    for name, n_points in index["tiles"].items():
        west, south = map(int, name.split("_"))
        tile = json.loads((TILES / f"{name}.json").read_text())
        assert tile["box"] == {"west": west, "south": south, "east": west + d, "north": south + d}
        lines = [ring for polygon in tile["land"] for ring in polygon] + tile["coast"] + tile["borders"]
        assert sum(len(r) for r in lines) == n_points
        for ring in lines:
            for x, y in ring:
                assert west - MARGIN_DEG - 1e-9 <= x <= west + d + MARGIN_DEG + 1e-9, (name, x)
                assert south - MARGIN_DEG - 1e-9 <= y <= south + d + MARGIN_DEG + 1e-9, (name, y)
                assert round(x, 2) == x and round(y, 2) == y  # on the 0.01 deg grid
            assert all(a != b for a, b in zip(ring, ring[1:]))  # no point repeated
        places = tile["places"]
        assert all(west <= p[0] <= west + d and south <= p[1] <= south + d for p in places)
        assert [p[2] for p in places] == sorted((p[2] for p in places), reverse=True)
        total += n_points
    # every place of the gazetteer is in exactly one tile
    all_places = json.loads((BASEMAP / "places.json").read_text())
    in_tiles = sum(len(json.loads((TILES / f"{n}.json").read_text())["places"]) for n in index["tiles"])
    assert in_tiles == len(all_places)
    # the world's land at 1:50m (80,274 points) is there, with its coast as lines beside it
    assert total > 80_000
