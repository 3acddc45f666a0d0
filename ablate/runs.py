"""The run folders under a runs root, one line each (``ablate runs [ROOT]``).

A run folder is a folder holding ``config.yaml`` (``ablate fit``'s, or a classical method's
from ``ablate eval method=...``); the root is searched recursively, not below a run folder
(wandb keeps a ``config.yaml`` of its own in there) nor into hidden folders. Each line: the
folder (relative to the root), encoder, model (the backbone, ``-<net>`` where it is not the
U-Net; or the classical method), env, scale, seed, epochs trained (the highest epoch in
``logs/metrics.csv``, counting from 1; else ``checkpoints/last.ckpt``'s, read weights-only),
the best val loss (the lowest ``val/loss`` in metrics.csv) and the satisfaction rates of its
``results*.json`` (``val 0.52 [0.40, 0.64] (64)``: rate, 95% Wilson interval and
specifications), then each evaluation under way (``ode_steps100: evaluating, 161 of 512
specs``, from its ``eval<tag>.partial.json``) or interrupted (``interrupted at 161 of 512
specs``; a rerun resumes it). A run with no results is ``training`` while a live process
holds its lock (:func:`ablate.run_folder.holder`), else ``interrupted`` (``ablate fit --from
RUN run.resume=true`` continues it). A file that cannot be read shows ``?`` (and nothing
stops); one that is not there shows ``-``.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import astuple, dataclass
from pathlib import Path

import yaml

from ablate.naming import ablate_home, model_name

UNREADABLE, ABSENT = "?", "-"
HEADER = ("run", "encoder", "model", "env", "scale", "seed", "epochs", "best val loss", "satisfaction")


@dataclass
class RunLine:
    run: str
    encoder: str
    model: str
    env: str
    scale: str
    seed: str
    epochs: str
    best_val_loss: str
    satisfaction: str


def runs_root(root: str | Path | None = None) -> Path:
    """``root``, or ``$ABLATE_HOME/runs``."""
    return Path(root) if root else ablate_home() / "runs"


def find_runs(root: Path) -> list[Path]:
    """Every run folder under ``root`` (``root`` itself included), sorted."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such runs root (a folder of run folders)")
    found = []
    for here, dirs, files in os.walk(root):
        if "config.yaml" in files:
            found.append(Path(here))
            dirs[:] = []  # nothing below a run folder is another run
        else:
            dirs[:] = sorted(d for d in dirs if not d.startswith("."))
    return sorted(found)


def list_runs(root: Path) -> list[RunLine]:
    return [describe(folder, root) for folder in find_runs(root)]


def describe(folder: Path, root: Path) -> RunLine:
    """One run folder's line; unreadable parts are ``?``."""
    folder = Path(folder)
    classical, settings = _settings(folder / "config.yaml")
    epochs, loss = (ABSENT, ABSENT) if classical else _training(folder)
    return RunLine(folder.relative_to(root).as_posix(), *settings, epochs, loss, _satisfaction(folder, classical))


def is_live(folder: Path) -> bool:
    """A live process (``ablate fit``, or an ``ablate eval`` of the run) writes the folder now."""
    from ablate.run_folder import holder

    return holder(folder) is not None


def _settings(path: Path) -> tuple[bool, list[str]]:
    """(a classical method's?, [encoder, model, env, scale, seed]) of a ``config.yaml``."""
    try:
        cfg = yaml.safe_load(path.read_text())
    except (OSError, ValueError, yaml.YAMLError):
        cfg = None
    if not isinstance(cfg, dict):
        return False, [UNREADABLE] * 5
    get = lambda *keys: _get(cfg, keys)  # noqa: E731
    if "method" in cfg:  # a classical method: nothing trained
        return True, [ABSENT, get("method", "name"), get("env", "name"), ABSENT, get("seed")]
    backbone, net = get("backbone", "name"), _get(cfg, ("model", "net"), "unet")
    model = model_name(backbone, net) if UNREADABLE not in (backbone, net) else UNREADABLE
    return False, [get("encoder", "name"), model, get("env", "name"), get("scale"), get("seed")]


def _get(cfg: dict, keys: tuple[str, ...], missing: str = UNREADABLE) -> str:
    value = cfg
    for key in keys:
        if not isinstance(value, dict) or key not in value:
            return missing
        value = value[key]
    return str(value) if isinstance(value, (str, int, float)) and not isinstance(value, bool) else UNREADABLE


def _training(folder: Path) -> tuple[str, str]:
    """(epochs trained, best val loss) from ``logs/metrics.csv``, else the epochs from
    ``checkpoints/last.ckpt``."""
    metrics = folder / "logs" / "metrics.csv"
    if metrics.exists():
        try:
            with open(metrics, newline="") as f:
                rows = list(csv.DictReader(f))
            epochs = [int(float(r["epoch"])) for r in rows if r.get("epoch")]
            losses = [float(r["val/loss"]) for r in rows if r.get("val/loss")]
        except (OSError, ValueError, csv.Error, UnicodeDecodeError, TypeError):
            return UNREADABLE, UNREADABLE
        finite = [v for v in losses if not math.isnan(v)]
        loss = f"{min(finite):.4g}" if finite else "nan" if losses else ABSENT
        if epochs:
            return str(max(epochs) + 1), loss
        return _checkpoint_epochs(folder), loss
    return _checkpoint_epochs(folder), ABSENT


def _checkpoint_epochs(folder: Path) -> str:
    path = folder / "checkpoints" / "last.ckpt"
    if not path.exists():
        return ABSENT
    import torch

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
        return str(int(state["epoch"]) + 1)
    except Exception:  # noqa: BLE001 (any unreadable checkpoint: truncated, refused, not a dict)
        return UNREADABLE


def _rate(m: dict) -> str:
    """``0.52 [0.40, 0.64] (64)``: a split's rate, its Wilson interval, its specifications."""
    from ablate.rates import with_interval

    return f"{with_interval(m['satisfaction'], int(m['n_specs']), digits=2)} ({m['n_specs']})"


def _satisfaction(folder: Path, classical: bool = False) -> str:
    """``val 0.52 [0.40, 0.64] (64)`` per split, per results file (the fit's ``results.json``
    first, unlabelled; the others labelled by their tag), then the evaluations under way or
    interrupted, and ``training`` / ``interrupted`` for a trained run without results."""
    files = sorted(folder.glob("results*.json"), key=lambda p: (p.name != "results.json", p.name))
    live = is_live(folder)
    parts = []
    for path in files:
        tag = path.name[len("results"):-len(".json")].lstrip("-")
        label = f"{tag}: " if tag else ""
        try:
            metrics = json.loads(path.read_text())["metrics"]
            text = " ".join(f"{split} {_rate(m)}" for split, m in metrics.items())
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            text = UNREADABLE
        parts.append(label + (text or ABSENT))
    partial = sorted(folder.glob("eval*.partial.json"))
    for path in partial:  # an evaluation under way, or interrupted
        tag = path.name[len("eval"):-len(".partial.json")].lstrip("-")
        try:
            saved = json.loads(path.read_text())
            done = f"{len(saved['rows'])} of {len(saved['key']['specs'])} specs"
        except (OSError, ValueError, KeyError, TypeError):
            done = UNREADABLE
        parts.append((f"{tag}: " if tag else "") + (f"evaluating, {done}" if live else f"interrupted at {done}"))
    if not classical and not (folder / "results.json").exists() and not any(p.name == "eval.partial.json"
                                                                           for p in partial):
        parts.insert(0, "training" if live else "interrupted")
    elif classical and not files and not partial:
        parts.append("evaluating" if live else "interrupted")
    return "; ".join(parts) or ABSENT


def interrupted(line: RunLine) -> bool:
    return "interrupted" in line.satisfaction


def format_runs(root: Path, runs: list[RunLine]) -> str:
    if not runs:
        return f"no run folders (folders holding config.yaml) under {root}"
    rows = [astuple(r) for r in runs]
    widths = [max(len(str(r[i])) for r in [HEADER, *rows]) for i in range(len(HEADER))]
    line = lambda r: "  ".join(str(v).ljust(w) for v, w in zip(r, widths)).rstrip()  # noqa: E731
    count = f"{len(runs)} run folder{'' if len(runs) == 1 else 's'}"
    out = [f"{count} under {root}", line(HEADER), line(tuple("-" * w for w in widths)), *map(line, rows)]
    stopped = [r for r in runs if interrupted(r)]
    if stopped:
        example = Path(root) / stopped[0].run
        out.append(f"{len(stopped)} interrupted: continue a training with ablate fit --from {example} "
                   "run.resume=true, an evaluation by rerunning its ablate eval")
    return "\n".join(out)


# what `ablate report` and `ablate runs` read of a run folder: everything but its weights and logs' extras
EXPORTED = ("config.yaml", "cell.json", "git.txt", "stats.json", "results*.json", "eval*.csv", "scenes*.json",
            "logs/metrics.csv")


def is_finished(folder: Path) -> bool:
    """A run whose fit has evaluated (its ``results.json`` is written), or a classical
    method's folder with an evaluation's ``results<tag>.json`` (it has no fit)."""
    folder = Path(folder)
    if (folder / "results.json").is_file():
        return True
    return _settings(folder / "config.yaml")[0] and any(folder.glob("results*.json"))


def export(root: Path, dest: Path) -> list[Path]:
    """Copy the result files (:data:`EXPORTED`) of every finished run folder under ``root``
    (:func:`is_finished`; one still training is left for a later export) to
    the same relative place under ``dest``, each written atomically; checkpoints and wandb stay
    behind. Returns the files written. A newer copy in ``dest`` is replaced, so rerunning as
    results arrive keeps ``dest`` current."""
    import shutil

    root, dest = Path(root), Path(dest)
    if dest.resolve() == root.resolve() or root.resolve() in dest.resolve().parents:
        raise ValueError(f"--export {dest}: must be outside the runs root {root}")
    written = []
    for folder in find_runs(root):
        if not is_finished(folder):
            continue
        for pattern in EXPORTED:
            for source in sorted(folder.glob(pattern)):
                target = dest / source.relative_to(root)
                target.parent.mkdir(parents=True, exist_ok=True)
                partial = target.with_name(target.name + ".partial")
                shutil.copy2(source, partial)
                os.replace(partial, target)
                written.append(target)
    return written


def flat_settings(folder: Path) -> dict[str, str]:
    """A run folder's ``config.yaml`` as dotted key -> value text; ValueError naming the file
    where it is missing or unreadable."""
    path = Path(folder) / "config.yaml"
    try:
        cfg = yaml.safe_load(path.read_text())
    except OSError:
        raise FileNotFoundError(f"{path}: no such file; is {folder} a run folder?") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(cfg, dict):
        raise ValueError(f"{path}: not a run's settings (expected a mapping)")
    out: dict[str, str] = {}

    def walk(value, prefix: str) -> None:
        if isinstance(value, dict) and value:
            for key, sub in value.items():
                walk(sub, f"{prefix}{key}.")
        else:
            out[prefix[:-1]] = json.dumps(value) if not isinstance(value, str) else value

    walk(cfg, "")
    return out


def diff_settings(a: Path, b: Path) -> list[tuple[str, str, str]]:
    """(key, value in ``a``, value in ``b``) for every setting that differs (``-``: absent)."""
    left, right = flat_settings(a), flat_settings(b)
    keys = list(dict.fromkeys([*left, *right]))
    return [(k, left.get(k, ABSENT), right.get(k, ABSENT)) for k in keys if left.get(k) != right.get(k)]


def format_diff(a: Path, b: Path, rows: list[tuple[str, str, str]]) -> str:
    if not rows:
        return f"{a} and {b}: the same settings"
    head = ("setting", str(a), str(b))
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(3)]
    line = lambda r: "  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip()  # noqa: E731
    count = f"{len(rows)} setting{'' if len(rows) == 1 else 's'} differ"
    return "\n".join([count, line(head), line(tuple("-" * w for w in widths)), *map(line, rows)])
