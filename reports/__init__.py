"""Figures and tables rebuilt from run results (``ablate report``): :mod:`reports.gather` (the
tidy table), :mod:`reports.views` (the figures' data), :mod:`reports.figures`,
:mod:`reports.tables` (markdown), :mod:`reports.paper` (the paper's numbers),
:mod:`reports.stats` (intervals and tests), :mod:`reports.paired` (the paired encoder
comparison) and :mod:`reports.build` (report.md)."""
