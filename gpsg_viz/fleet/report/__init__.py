"""The fleet report: one self-contained HTML page over a fleet output folder.

data reads DIR back, charts draws the SVG, page builds the HTML (pure), stills asks
the headless viewer for pictures of the worst recordings, write puts it together.
"""

from .data import ReportData, load_report_data
from .page import build_page
from .write import REPORT, write_report

__all__ = ["REPORT", "ReportData", "build_page", "load_report_data", "write_report"]
