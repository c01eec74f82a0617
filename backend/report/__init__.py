"""The trip report: a printable PDF of what happened to a shipment, tied to its raw dump.

content.py writes the words and tables, figures.py draws the map and charts (SVG), render.py
typesets them with trip_report.typ. The use case backend/usecases/reports.py gathers the
inputs from the store.
"""

from backend.report.content import ReportInputs, build
from backend.report.figures import TripSeries
from backend.report.render import PAPERS, ReportError, typeset

__all__ = ["PAPERS", "ReportError", "ReportInputs", "TripSeries", "build", "typeset"]
