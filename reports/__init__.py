"""Reports written from the results store."""

from .html import render_report, write_report

__all__ = ["render_report", "write_report"]
