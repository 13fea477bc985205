"""The self-contained HTML report of one gear (``shimmylab report``).

:func:`~shimmylab.report.build.build_report` runs the analyses and writes ``index.html``
with its images in ``img/`` (no network resources: inline CSS, local PNG files), building
everything in a temporary sibling folder that is renamed into place only when complete.
"""

from shimmylab.report.build import ReportOptions, build_report, resolve_gear

__all__ = ["ReportOptions", "build_report", "resolve_gear"]
