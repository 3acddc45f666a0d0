"""``ablate sweep FILE``: expand, skip finished cells, run the rest, summarise."""

from __future__ import annotations

import dataclasses
import difflib
import json
import os
from pathlib import Path

from ablate import folder_lock, run_folder
from ablate.config import GROUPS, ConfigError
from ablate.results_check import problem
from ablate.data import generate
from ablate.data.shards import write_json
from ablate.methods.base import METHODS, classical
from ablate.sweep.cell import CELL_FILE, classical_overrides, is_done, result_files
from ablate.sweep.executors import check_submitit, run_local, run_submitit
from ablate.sweep.spec import Cell, Sweep, load, settings_key


def cell_folder(root: Path, sweep: Sweep, cell: Cell) -> Path:
    """``<root>/<sweep name>/<cell id>``, refused unless that is two folders below ``root``
    once ``..`` and ``.`` are normalised away (symlinks the user made there are followed)."""
    folder = Path(root) / sweep.name / cell.id
    if os.path.dirname(os.path.dirname(os.path.abspath(folder))) != os.path.abspath(root):
        raise ConfigError(f"{sweep.path}: cell {cell.id}: its folder {folder} is not inside the runs root {root}")
    return folder


def check_owner(cell: Cell, folder: Path) -> None:
    """Refuse a folder whose ``cell.json`` is another cell's (other settings): one folder, one cell."""
    path = folder / CELL_FILE
    if not path.exists():
        return
    try:
        record = json.loads(path.read_text())
        theirs = (settings_key(record["overrides"], record["evals"]), record["method"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{path}: cannot read the cell record ({exc}); move the folder away and rerun") from None
    if theirs != (settings_key(cell.overrides, cell.evals), cell.method):
        raise ConfigError(f"{path}: the folder holds cell {record.get('label')!r} with other settings than "
                          f"cell {cell.label!r} ({cell.id}); move the folder away or rename the sweep")


def check_settings(sweep: Sweep, folders: dict[str, Path]) -> None:
    """Compose every cell's settings and every one of its evaluations' as its run will, before
    anything is launched or any folder made: an unknown group choice, a misspelt key or an
    out-of-range value refuses the whole sweep, naming the first such cell, the key and the
    value (and how many cells more are refused)."""
    refused = []
    for cell in sweep.cells:
        try:
            if cell.trained:
                _check_learned(cell, folders[cell.id])
            else:
                _check_classical(cell, folders[cell.id])
        except ValueError as exc:
            refused.append((cell, str(exc).splitlines()[0] if str(exc) else type(exc).__name__))
    if refused:
        cell, message = refused[0]
        more = f" ({len(refused) - 1} more of {len(sweep.cells)} cells refused)" if len(refused) > 1 else ""
        raise ConfigError(f"{sweep.path}: cell {cell.id}: {message}{more}; nothing was run")


def _in_eval(evals: list[str], call, *args):
    """``call(*args)``, its error prefixed by the evaluation it came from."""
    try:
        return call(*args)
    except ValueError as exc:
        if not evals:
            raise
        raise ConfigError(f"eval [{' '.join(evals)}]: {exc}") from None


def _check_learned(cell: Cell, folder: Path) -> None:
    """As :func:`ablate.sweep.cell.run_cell` fits and evaluates a trained cell."""
    from ablate.config import compose
    from ablate.config import compose_eval

    cfg = compose([*cell.overrides, f"run.dir={folder}", "run.resume=true"])
    for evals in cell.evals:
        _in_eval(evals, compose_eval, cfg, evals)


def _check_classical(cell: Cell, folder: Path) -> None:
    """As :func:`ablate.method_eval.evaluate_method` takes a classical cell's settings (the
    method's own against its defaults; the env's own defaults change values, not keys). The
    overrides a classical cell drops (fit-only keys, for the trained cells beside it) must
    still be fit keys or some classical method's settings: a misspelt one is refused, not
    silently dropped."""
    from ablate.config import compose
    from ablate.method_eval import split_overrides

    cls = METHODS[cell.method]
    kept = classical_overrides(cell)
    settings = {f.name for name in classical() for f in dataclasses.fields(METHODS[name].base_defaults())}
    own = [f.name for f in dataclasses.fields(cls.base_defaults())]
    fit_only = []
    for item in cell.overrides:
        key = item.split("=", 1)[0]
        if item in kept or key == "method" or key in settings:
            continue
        if "." not in key and key not in (*GROUPS, "scale"):  # no other plain word is a fit key
            near = difflib.get_close_matches(key, own, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; its settings: {', '.join(own)}"
            raise ConfigError(f"unknown setting {key!r} of method {cell.method}{hint}")
        fit_only.append(item)
    if fit_only:
        compose(fit_only)
    for evals in cell.evals:
        run, eval_keys, rest = split_overrides([*kept, *evals, f"run.dir={folder}"])
        _in_eval(evals, _check_method_eval, cell.method, own, compose(run), eval_keys, rest)


def _check_method_eval(name: str, own: list[str], cfg, eval_keys: list[str], rest: list[str]) -> None:
    from ablate.config import apply_overrides
    from ablate.config import compose_eval

    compose_eval(cfg, eval_keys)
    for item in rest:  # neither an eval key nor the method's: suggest the nearest of both
        key = item.split("=", 1)[0]
        if key not in own:
            near = difflib.get_close_matches(key, [*own, *cfg.eval, "split"], n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; its settings: {', '.join(own)}"
            raise ConfigError(f"unknown key {key!r} (neither an eval key nor a setting of method {name}){hint}")
    apply_overrides(METHODS[name].base_defaults(), rest)


def _status(cell: Cell, folder: Path) -> str:
    if is_done(cell, folder):
        return "done"
    return "partial" if folder.exists() else "todo"


def _headline(cell: Cell, folder: Path) -> str:
    """Satisfaction per split of the cell's last evaluation, e.g. ``val 0.516``."""
    files = [p for p in result_files(cell, folder) if p.exists() and problem(p) is None]
    if not files:
        return "-"
    metrics = json.loads(files[-1].read_text())["metrics"]
    return " ".join(f"{split} {m['satisfaction']:.3f}" for split, m in metrics.items())


def table(rows: list[tuple[str, ...]], header: tuple[str, ...]) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    line = lambda r: "  ".join(str(v).ljust(w) for v, w in zip(r, widths)).rstrip()
    return "\n".join([line(header), line(tuple("-" * w for w in widths)), *map(line, rows)])


def only(sweep: Sweep, patterns: list[str]) -> Sweep:
    """The sweep with the cells whose label or id matches one of the shell-style ``patterns``
    (``--only '*-s0'``: seed 0 of every cell); all cells without patterns. A pattern that
    matches nothing is refused, with the labels there are."""
    if not patterns:
        return sweep
    import fnmatch

    for pattern in patterns:
        if not any(fnmatch.fnmatchcase(c.label, pattern) or fnmatch.fnmatchcase(c.id, pattern) for c in sweep.cells):
            raise ConfigError(f"{sweep.path}: --only {pattern!r} matches no cell; cells: "
                              f"{', '.join(c.label for c in sweep.cells)}")
    kept = [c for c in sweep.cells if any(fnmatch.fnmatchcase(c.label, p) or fnmatch.fnmatchcase(c.id, p)
                                          for p in patterns)]
    return dataclasses.replace(sweep, cells=kept)


def dry_run(path: str | Path, root: str | Path | None = None, extra: list[str] = (),
            patterns: list[str] = ()) -> str:
    """The cells of a sweep file and their status, as a table, once every cell's settings
    compose (:func:`check_settings`); only those matching ``patterns`` (:func:`only`) if given."""
    sweep = only(load(path, extra), list(patterns))
    root = Path(root) if root else generate.ablate_home() / "runs"
    folders = {c.id: cell_folder(root, sweep, c) for c in sweep.cells}
    check_settings(sweep, folders)
    for c in sweep.cells:
        check_owner(c, folders[c.id])
    costs = cell_costs(sweep.cells, folders)
    rows = [(c.id, c.method, _status(c, folders[c.id]), len(c.evals), costs[c.id][1], " ".join(c.overrides))
            for c in sweep.cells]
    count = f"{len(sweep.cells)} cell{'' if len(sweep.cells) == 1 else 's'}"
    return (f"{sweep.name}: {count} under {root / sweep.name}\n"
            + table(rows, ("cell", "method", "status", "evals", "minutes", "overrides"))
            + "\n" + cost_line(sweep.cells, folders, costs))


def measured_minutes(folder: Path) -> float | None:
    """The minutes the cell processes of ``folder`` ran in all (every try, from the lines the
    local executor ends each one with in ``log.txt``), if one of them finished (exit 0)."""
    from ablate.sweep.executors import DONE_LINE, LOG_FILE

    try:
        lines = (folder / LOG_FILE).read_text(errors="replace").splitlines()
    except OSError:
        return None
    tries = []
    for line in lines:
        if line.startswith(DONE_LINE):
            try:
                seconds, code = line[len(DONE_LINE):].split(" s, exit ")
                tries.append((float(seconds), int(code)))
            except ValueError:
                continue
    if not any(code == 0 for _, code in tries):
        return None
    return sum(seconds for seconds, _ in tries) / 60


def cell_costs(cells: list[Cell], folders: dict[str, Path]) -> dict[str, tuple[float | None, str]]:
    """Per cell: (minutes, how it is known). A finished cell's are measured; a cell to run is
    estimated from its finished seeds (the same settings but the seed), else the median of
    the finished cells of the sweep; ``?`` with nothing finished to go by."""
    import statistics

    measured = {c.id: measured_minutes(folders[c.id]) for c in cells if is_done(c, folders[c.id])}
    known = [m for m in measured.values() if m is not None]
    out = {}
    for c in cells:
        if c.id in measured:
            m = measured[c.id]
            out[c.id] = (0.0, f"{m:.1f} ran" if m is not None else "done")
            continue
        seeds = [measured.get(o.id) for o in cells if o.id != c.id and _sans_seed(o) == _sans_seed(c)]
        seeds = [m for m in seeds if m is not None]
        if seeds:
            m = statistics.mean(seeds)
            out[c.id] = (m, f"~{m:.1f} (its seeds)")
        elif known:
            m = statistics.median(known)
            out[c.id] = (m, f"~{m:.1f} (median)")
        else:
            out[c.id] = (None, "?")
    return out


def _sans_seed(cell: Cell) -> list[str]:
    return sorted(o for o in cell.overrides if not o.startswith("seed="))


def cost_line(cells: list[Cell], folders: dict[str, Path], costs: dict) -> str:
    """``cost: 4 cells to run x ~3.0 min = ~12 min on one worker (...)``."""
    todo = [c for c in cells if not is_done(c, folders[c.id])]
    if not todo:
        return "cost: nothing to run, every cell is done"
    minutes = [costs[c.id][0] for c in todo]
    known = [m for m in minutes if m is not None]
    finished = sum(1 for c in cells if is_done(c, folders[c.id]) and measured_minutes(folders[c.id]) is not None)
    head = f"cost: {len(todo)} cell{'' if len(todo) == 1 else 's'} to run"
    if not known:
        return (f"{head}, minutes unknown: no finished cell of this sweep to measure; run one first "
                "(--only PATTERN) and the others are estimated from it")
    total = sum(known)
    unknown = f", {len(minutes) - len(known)} unknown" if len(known) < len(minutes) else ""
    return (f"{head} x ~{total / len(known):.1f} min = ~{total:.0f} min on one worker{unknown} "
            f"(--workers N: about 1/N of it; measured on {finished} finished cell{'' if finished == 1 else 's'})")


def prepare_data(cells: list[Cell]) -> None:
    """Build every dataset the cells need, once each, before any cell starts (so parallel
    cells never generate the same dataset at the same time). The cells' settings were
    checked (:func:`check_settings`); a cell whose data settings still do not compose is left
    to fail on its own, with its log."""
    from ablate.config import compose
    from ablate.factory import dataset_root
    from ablate.method_eval import RUN_KEYS

    seen = set()
    for c in cells:
        keys = c.overrides if c.trained else [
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
              progress: bool = True, patterns: list[str] = ()) -> tuple[str, int]:
    """Run every unfinished cell (of those matching ``patterns``, :func:`only`); returns the
    summary table and the number of failed cells. Every cell's settings are checked first
    (:func:`check_settings`): one bad cell refuses the sweep before any folder is made."""
    sweep = only(load(path, extra), list(patterns))
    root = Path(root) if root else generate.ablate_home() / "runs"
    options = dict(sweep.executor)
    name = executor or options.pop("name", "local")
    options.pop("name", None)  # when --executor chose
    if cluster is not None:
        options["cluster"] = cluster
    if name not in ("local", "submitit"):
        raise ValueError(f"{path}: unknown executor {name!r}; choose local or submitit")
    if name == "submitit":
        check_submitit(options, str(path))
    folders = {c.id: cell_folder(root, sweep, c) for c in sweep.cells}
    check_settings(sweep, folders)
    for c in sweep.cells:  # before a done cell is skipped: its results must be its own
        check_owner(c, folders[c.id])
    busy = {c.id: run_folder.holder(folders[c.id]) for c in sweep.cells}  # run now by another process
    todo = [c for c in sweep.cells if not busy[c.id] and not is_done(c, folders[c.id])]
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
        if outcome is None and busy[c.id]:
            status, note = "skipped (running elsewhere)", folder_lock.describe(busy[c.id])
        elif outcome is None:
            status, note = "skipped (done)", ""
        elif outcome.ok and is_done(c, folder):
            status, note = f"ran {outcome.seconds:.0f} s", ""
        else:
            failed += 1
            status, note = "FAILED", f"log: {outcome.log}"
        rows.append((c.id, status, _headline(c, folder), note))
    elsewhere = sum(1 for c in sweep.cells if busy[c.id] and folders[c.id] not in by_folder)
    end = (f"{failed} of {len(sweep.cells)} cells failed" if failed else
           f"{elsewhere} of {len(sweep.cells)} cells still running in another process" if elsewhere else
           f"all {len(sweep.cells)} cells done")
    summary = table(rows, ("cell", "status", "satisfaction", "")) + "\n" + end
    return summary, failed
