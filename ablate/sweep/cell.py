"""Running one sweep cell: fit it (resuming from its last checkpoint) unless its training is
finished, then each of its evaluations unless its results exist. A cell is done when every
one of its result files exists and can be trusted (:mod:`ablate.results_check`); ``python -m
ablate.sweep.cell CELL_JSON`` runs one cell in its own process (what the executors call)."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from ablate import run_folder
from ablate.evaluate import result_tag
from ablate.methods.base import METHODS
from ablate.method_eval import RUN_KEYS, RUN_PREFIXES
from ablate.results_check import problem
from ablate.sweep.spec import Cell

CELL_FILE = "cell.json"


def result_files(cell: Cell, folder: Path) -> list[Path]:
    """The files a finished cell has: its fit's ``results.json`` (trained cells) and one
    ``results<tag>.json`` per evaluation."""
    files = [folder / "results.json"] if cell.trained else []
    return files + [folder / f"results{result_tag(e)}.json" for e in own_evals(cell)]


def own_evals(cell: Cell) -> list[list[str]]:
    """The evaluations a cell runs besides its fit's: a trained cell's evaluation without
    overrides (a sweep file with no ``eval`` section) is the one its fit ends with."""
    return [e for e in cell.evals if e or not cell.trained]


def trusted(path: Path) -> bool:
    """True where the results file at ``path`` exists and passes :func:`check_results`; one
    that exists and fails is said on stderr (it is redone)."""
    if not path.exists():
        return False
    reason = problem(path)
    if reason:
        print(f"redoing: {reason}", file=sys.stderr, flush=True)
    return reason is None


def is_done(cell: Cell, folder: Path) -> bool:
    """Every result file of the cell exists and can be trusted (:mod:`ablate.results_check`)."""
    return all(trusted(p) for p in result_files(cell, folder))


def classical_overrides(cell: Cell) -> list[str]:
    """A classical cell's overrides as ``ablate eval method=...`` takes them: env, seed and
    data keys, and the method's own settings; fit-only keys (scale, encoder, ...) dropped."""
    fields = {f.name for f in dataclasses.fields(METHODS[cell.method].defaults())}
    out = []
    for item in cell.overrides:
        key = item.split("=", 1)[0]
        if key in RUN_KEYS or key.startswith(RUN_PREFIXES) or key in fields:
            out.append(item)
    return out


def run_cell(cell: Cell, folder: Path) -> Path:
    """Run what is left of ``cell`` in ``folder`` (which holds its ``cell.json``, written by
    :func:`ablate.sweep.run.run_sweep`); returns the folder. The folder is locked for the
    whole cell (:func:`ablate.run_folder.writing`): a second sweep running it is refused."""
    with run_folder.writing(folder):
        return _run_cell(cell, folder)


def _run_cell(cell: Cell, folder: Path) -> Path:
    if cell.trained:
        from ablate.fit import evaluate_run, fit  # Lightning and PyG: only where a model trains

        if not trusted(folder / "results.json"):
            if fit([*cell.overrides, f"run.dir={folder}", "run.resume=true"]) is None:
                return folder  # a DDP worker process: rank 0 runs the evaluations
        for evals in own_evals(cell):
            tag = result_tag(evals)
            if not trusted(folder / f"results{tag}.json"):
                evaluate_run(folder, overrides=evals, tag=tag)
    else:
        from ablate.method_eval import evaluate_method

        for evals in cell.evals:
            tag = result_tag(evals)
            if not trusted(folder / f"results{tag}.json"):
                evaluate_method(cell.method, [*classical_overrides(cell), *evals, f"run.dir={folder}"], tag=tag)
    return folder


def main(argv: list[str]) -> int:
    """``python -m ablate.sweep.cell CELL_JSON``: run the cell described in a ``cell.json``."""
    import logging

    from ablate import quiet, threads

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    quiet.apply(quiet.inherited())  # as quiet as the sweep that started it (ablate -v sweep: not)
    threads.apply(threads.configured())  # the share its executor gave it ($ABLATE_THREADS)
    path = Path(argv[0])
    record = json.loads(path.read_text())
    cell = Cell(**{k: record[k] for k in ("id", "label", "overrides", "evals", "method", "values")})
    run_cell(cell, path.parent)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
