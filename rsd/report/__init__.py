"""Comparison reports: read a results store, write Markdown + self-contained HTML + figures.

``build_report(results_dir, out_dir)`` is the entry point (``rsd report`` on the command line).
The report only reads the store; see ``docs/report.md`` for what each section shows.
"""

from rsd.report.build import assemble_report, build_report
from rsd.report.stats import Summary, summarize
from rsd.results.reader import Results, open_results

__all__ = ["Results", "Summary", "assemble_report", "build_report", "open_results", "summarize"]
