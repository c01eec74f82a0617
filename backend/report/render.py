"""Typeset the trip report with Typst (typst-py, the compiler as a Python extension).

Typst was chosen over an HTML-to-PDF engine because it is one wheel with its fonts embedded:
nothing to install from Debian, no system fonts read (`ignore_system_fonts`), no network, and
the same input gives the same bytes (a fixed document timestamp), which is what a report that
stands as evidence needs.
"""

from __future__ import annotations

import json
import tempfile
from datetime import datetime
from pathlib import Path

PAPERS = {"a4": "a4", "letter": "us-letter"}
TEMPLATE = Path(__file__).with_name("trip_report.typ")


class ReportError(Exception):
    """The report could not be typeset (a bug: the content is ours)."""


def typeset(content: dict, figures: dict[str, bytes], *, paper: str = "a4", made_at: datetime) -> bytes:
    """The PDF of `content` (content.build) with `figures` (file name -> SVG) beside it."""
    import typst

    if paper not in PAPERS:
        raise ValueError(f"paper: one of {', '.join(PAPERS)}")
    with tempfile.TemporaryDirectory(prefix="mrec-report-") as tmp:
        root = Path(tmp)
        (root / "content.json").write_text(json.dumps(content, ensure_ascii=False), encoding="utf-8")
        for name, svg in figures.items():
            (root / name).write_bytes(svg)
        main = root / "trip_report.typ"
        main.write_text(TEMPLATE.read_text(encoding="utf-8"), encoding="utf-8")
        try:
            return typst.compile(
                str(main),
                root=str(root),
                sys_inputs={"paper": PAPERS[paper]},
                ignore_system_fonts=True,
                timestamp=made_at,
            )
        except Exception as exc:  # typst raises its own TypstError with the source location
            raise ReportError(f"the report could not be typeset: {exc}") from exc
