"""Reports written from a run's results: the HTML report, the validation pages, exports.

Layout (each module imports only those above it): ``format.py`` and ``style.py`` (the
formatters and the figures' encoding); ``context.py`` (what a section reads: the
:class:`ReportSource` protocol, the case table, :class:`ReportContext`); the section modules
(``core.py`` and one per kind of study); ``sections.py`` (:data:`SECTIONS`, the order);
``html.py`` (the page); ``validation.py`` (the release batteries' pages); ``export.py``
(tables, figures and versions for a paper). Reports read data only: they import nothing of
``bench``, and the run's verdict is handed to them (``bench.results.verdict``), never
decided here.
"""

__all__ = ["render_report", "write_report", "ReportSource"]


def __getattr__(name):
    """The page's entry points, imported when first asked for: a command that needs only the
    formatters (``reports.format``) does not load matplotlib (0.35 s of every start-up)."""
    if name == "ReportSource":
        from .context import ReportSource  # deferred: matplotlib

        return ReportSource
    if name in ("render_report", "write_report"):
        from . import html  # deferred: matplotlib

        return getattr(html, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
