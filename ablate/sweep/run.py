"""``ablate sweep FILE``: expand, skip finished cells, run the rest, summarise."""

from __future__ import annotations

import json
from pathlib import Path

from ablate.data import generate
from ablate.data.shards import write_json
from ablate.sweep.cell import CELL_FILE, is_done, result_files
from ablate.sweep.executors import run_local, run_submitit
from ablate.sweep.spec import Cell, Sweep, load


def cell_folder(root: Path, sweep: Sweep, cell: Cell) -> Path:
    return root / sweep.name / cell.id


def _status(cell: Cell, folder: Path) -> str:
    if is_done(cell, folder):
        return "done"
    return "partial" if folder.exists() else "todo"


def _headline(cell: Cell, folder: Path) -> str:
    """Satisfaction per split of the cell's last evaluation, e.g. ``val 0.516``."""
    files = [p for p in result_files(cell, folder) if p.exists()]
    if not files:
        return "-"
    metrics = json.loads(files[-1].read_text())["metrics"]
    return " ".join(f"{split} {m['satisfaction']:.3f}" for split, m in metrics.items())


def table(rows: list[tuple[str, ...]], header: tuple[str, ...]) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    line = lambda r: "  ".join(str(v).ljust(w) for v, w in zip(r, widths)).rstrip()
    return "\n".join([line(header), line(tuple("-" * w for w in widths)), *map(line, rows)])


def dry_run(path: str | Path, root: str | Path | None = None, extra: list[str] = ()) -> str:
    """The cells of a sweep file and their status, as a table."""
    sweep = load(path, extra)
    root = Path(root) if root else generate.ablate_home() / "runs"
    rows = [(c.id, c.method, _status(c, cell_folder(root, sweep, c)), len(c.evals), " ".join(c.overrides))
            for c in sweep.cells]
    return f"{sweep.name}: {len(sweep.cells)} cells under {root / sweep.name}\n" + table(
        rows, ("cell", "method", "status", "evals", "overrides"))


def prepare_data(cells: list[Cell]) -> None:
    """Build every dataset the cells need, once each, before any cell starts (so parallel
    cells never generate the same dataset at the same time). A cell whose settings do not
    compose is left to fail on its own, with its log."""
    from ablate.config import compose
    from ablate.fit import dataset_root
    from ablate.methods.run import RUN_KEYS

    seen = set()
    for c in cells:
        keys = c.overrides if c.method == "learned" else [
            o for o in c.overrides if o.split("=", 1)[0] in RUN_KEYS or o.startswith("data.")]
        try:
            cfg = compose(keys)
        except ValueError:
            continue  # a bad override: the cell fails on its own, with its log
        key = (cfg.env.name, str(cfg.data))
        if key not in seen:
            seen.add(key)
            dataset_root(cfg)


def run_sweep(path: str | Path, root: str | Path | None = None, executor: str | None = None,
              workers: int | None = None, cluster: str | None = None, extra: list[str] = (),
              progress: bool = True) -> tuple[str, int]:
    """Run every unfinished cell; returns the summary table and the number of failed cells."""
    sweep = load(path, extra)
    root = Path(root) if root else generate.ablate_home() / "runs"
    options = dict(sweep.executor)
    name = executor or options.pop("name", "local")
    options.pop("name", None)  # when --executor chose
    if cluster is not None:
        options["cluster"] = cluster
    folders = {c.id: cell_folder(root, sweep, c) for c in sweep.cells}
    todo = [c for c in sweep.cells if not is_done(c, folders[c.id])]
    for c in todo:
        folders[c.id].mkdir(parents=True, exist_ok=True)
        write_json(folders[c.id] / CELL_FILE, {"sweep": sweep.name, "cell": c.id, **c.to_json()})
    if todo:
        prepare_data(todo)
    if todo and name == "local":
        outcomes = run_local([folders[c.id] for c in todo], workers or options.get("workers", 1), progress)
    elif todo and name == "submitit":
        outcomes = run_submitit([folders[c.id] for c in todo], root / sweep.name, options, progress)
    elif todo:
        raise ValueError(f"{path}: unknown executor {name!r}; choose local or submitit")
    else:
        outcomes = []
    by_folder = {o.folder: o for o in outcomes}
    rows, failed = [], 0
    for c in sweep.cells:
        folder = folders[c.id]
        outcome = by_folder.get(folder)
        if outcome is None:
            status, note = "skipped (done)", ""
        elif outcome.ok and is_done(c, folder):
            status, note = f"ran {outcome.seconds:.0f} s", ""
        else:
            failed += 1
            status, note = "FAILED", f"log: {outcome.log}"
        rows.append((c.id, status, _headline(c, folder), note))
    summary = table(rows, ("cell", "status", "satisfaction", "")) + (
        f"\n{failed} of {len(sweep.cells)} cells failed" if failed else f"\nall {len(sweep.cells)} cells done")
    return summary, failed
