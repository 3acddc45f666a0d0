"""Example scenes, read from the ``scenes*.json`` files that ``ablate eval run=DIR scenes=N``
writes beside a run's results (:mod:`ablate.scenes` documents the format): found under a runs
root, read and checked. Nothing is loaded or planned here: the files hold the planned states
(and, for simulated envs, the executed ones) with their exact robustness."""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reports.gather import SKIP_DIRS

SCENES = re.compile(r"scenes(-.+)?\.json")
HOW = "run `ablate eval run=DIR scenes=8` on a trained run to make one"


@dataclass
class Scene:
    spec: int  # index of the specification in its dataset
    template: str
    formula: str  # STL text (ablate.stl.parse reads it)
    x0: np.ndarray  # (n,) initial state
    planned: np.ndarray  # (k, T + 1, n): the k best plans' states, best first
    planned_rho: list[float]
    best_rho: float  # the evaluation's score: the executed plan's (simulated envs), else the best rollout's
    satisfied: bool
    executed: np.ndarray | None = None  # (T + 1, n): simulated envs, the chosen plan run in the simulator
    executed_rho: float | None = None


@dataclass
class Scenes:
    path: Path
    run: str  # the run folder
    env: str  # envs.make(env) draws it
    planned_states: str  # "rollout" or "predicted"
    scenes: list[Scene]


def find_scenes(root: Path) -> list[Path]:
    """``scenes*.json`` under ``root`` (sorted; wandb, checkpoint, log and hidden folders skipped)."""
    found = []
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.startswith("."))
        found += [Path(folder) / f for f in sorted(files) if SCENES.fullmatch(f)]
    return found


def pick(root: Path, choice: Path | None = None) -> Path | None:
    """The scenes file to draw: ``choice`` (a scenes file, or a run folder: its newest one),
    else the newest under ``root``; None when there is none. A ``choice`` that does not exist
    is a FileNotFoundError."""
    if choice is not None:
        choice = Path(choice)
        if choice.is_file():
            return choice
        if not choice.is_dir():
            raise FileNotFoundError(f"{choice}: no such scenes file or run folder (--scenes)")
        root = choice
    found = find_scenes(root)
    return max(found, key=lambda p: (p.stat().st_mtime, str(p))) if found else None


def _array(path: Path, where: str, value, ndim: int) -> np.ndarray:
    try:
        out = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: {where} is not an array of numbers") from None
    if out.ndim != ndim or out.size == 0:
        raise ValueError(f"{path}: {where} must be a non-empty {ndim}-D array, got shape {out.shape}")
    return out


def _number(path: Path, where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{path}: {where} must be a number, got {value!r}")
    return float(value)


def _scene(path: Path, i: int, s) -> Scene:
    where = f"scenes[{i}]"
    if not isinstance(s, dict):
        raise ValueError(f"{path}: {where} is not a mapping")
    missing = [k for k in ("spec", "template", "formula", "x0", "planned", "planned_rho", "best_rho")
               if k not in s]
    if missing:
        raise ValueError(f"{path}: {where} has no {', '.join(missing)}")
    if not isinstance(s["formula"], str):
        raise ValueError(f"{path}: {where}.formula must be STL text, got {s['formula']!r}")
    planned = _array(path, f"{where}.planned", s["planned"], 3)
    executed = None if s.get("executed") is None else _array(path, f"{where}.executed", s["executed"], 2)
    best = _number(path, f"{where}.best_rho", s["best_rho"])
    executed_rho = None if s.get("executed_rho") is None else _number(path, f"{where}.executed_rho",
                                                                      s["executed_rho"])
    return Scene(spec=s["spec"], template=str(s["template"]), formula=s["formula"],
                 x0=_array(path, f"{where}.x0", s["x0"], 1), planned=planned,
                 planned_rho=[_number(path, f"{where}.planned_rho", r) for r in s["planned_rho"]],
                 best_rho=best, satisfied=bool(s.get("satisfied", best > 0)),
                 executed=executed, executed_rho=executed_rho)


def read_scenes(path: Path) -> Scenes:
    """One scenes file, checked; a ValueError naming the file and the field if it is not one."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable JSON file ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping with env and scenes")
    if not isinstance(data.get("env"), str):
        raise ValueError(f"{path}: env must be an env name, got {data.get('env')!r}")
    if not isinstance(data.get("scenes"), list) or not data["scenes"]:
        raise ValueError(f"{path}: scenes must be a non-empty list")
    scenes = [_scene(path, i, s) for i, s in enumerate(data["scenes"])]
    return Scenes(path, str(data.get("run") or path.parent), data["env"], str(data.get("planned_states", "")),
                  scenes)
