"""``ablate sweep FILE``: a study as one grid file, run anywhere, resumable.

- :mod:`ablate.sweep.spec`: the file format, its checks, and the expansion into cells;
- :mod:`ablate.sweep.cell`: running one cell (fit if needed, then its evaluations);
- :mod:`ablate.sweep.executors`: ``local`` worker processes and ``submitit`` (SLURM).
"""
