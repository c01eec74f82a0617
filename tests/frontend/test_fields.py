"""frontend/fields.json, the one table of what the dashboard draws, against the fused columns it
names (fusion/columns.py): every field exists with the same unit, every panel and the trace name
fields of the table, and a chart never shows two series in one colour."""

from __future__ import annotations

import json
import re
from pathlib import Path

from fusion.columns import FUSED_COLUMNS

TABLE = json.loads((Path(__file__).resolve().parents[2] / "frontend" / "fields.json").read_text())


def test_every_field_is_a_fused_column_with_its_unit():
    for name, f in TABLE["fields"].items():
        assert name in FUSED_COLUMNS, f"{name} is not a fused column"
        assert f["unit"] == FUSED_COLUMNS[name], (name, f["unit"], FUSED_COLUMNS[name])
        assert isinstance(f["digits"], int) and f["label"]
        if "color" in f:
            assert re.fullmatch(r"#[0-9a-f]{6}", f["color"]), (name, f["color"])


CHARTS = TABLE["panels"] + TABLE["field_charts"]


def test_panels_and_the_trace_name_fields_of_the_table():
    fields = TABLE["fields"]
    keys = [p["key"] for p in CHARTS]
    assert len(set(keys)) == len(keys) and len({p["id"] for p in CHARTS}) == len(keys)
    for p in CHARTS:
        assert p["fields"] and all(n in fields and "color" in fields[n] for n in p["fields"]), p
        colours = [fields[n]["color"] for n in p["fields"]]
        assert len(set(colours)) == len(colours), f"panel {p['key']} draws two series in one colour"
        units = {fields[n]["unit"] for n in p["fields"]}
        assert len(units) == 1, f"panel {p['key']}: one unit"
        unit = units.pop()
        written = {fields[n].get("symbol", unit) for n in p["fields"]}
        assert f"({unit})" in p["axis"] or f"({written.pop()})" in p["axis"], f"panel {p['key']}: its unit on its axis"
        assert len(p["axis"]) <= 16, f"panel {p['key']}: an axis label that fits a 130 px chart"
        y = p["y"]
        assert ("fixed" in y) != ("min_span" in y), p
    trace = TABLE["trace"]
    assert trace["x"] in trace["fields"] and trace["y"] in trace["fields"]
    assert all(n in fields for n in trace["fields"])


def test_a_wrapping_field_is_drawn_as_dots_on_a_fixed_axis():
    for name, f in TABLE["fields"].items():
        if "wrap" in f:
            assert f.get("draw") == "dots", name
            panel = next(p for p in CHARTS if name in p["fields"])
            assert panel["y"]["fixed"] == [0, f["wrap"]], panel


def test_the_field_picker_offers_every_stored_series():
    """Item 4 of issue 14's section 3: charts for any stored field, not only the Fig 5-7 set."""
    shown = {n for p in CHARTS for n in p["fields"]} | set(TABLE["trace"]["fields"])
    not_charted = {"t_s", "utc_ms"}  # the time axis itself
    assert set(FUSED_COLUMNS) - not_charted - shown == set()
    assert all(p["fields"] and p["id"].startswith("fc-") for p in TABLE["field_charts"])
