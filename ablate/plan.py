"""``ablate plan "<STL>" run=DIR x0=[x,y]``: plan for a typed specification and draw it."""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import torch

from ablate.evaluate import best_score, rank_plans
from ablate.plan_figure import caption, highlight
from ablate.precision import SAMPLING, sampling_dtype
from ablate.solver import resolve_device
from ablate.stl import parse


@dataclass
class PlanConfig:
    run: str = ""  # a finished `ablate fit` run folder
    # initial state [x, y] or the full state. Typed Any so that a bad value (x0=abc) reaches
    # check_config, which says what x0 must be, instead of an OmegaConf type error.
    x0: Any = None
    samples: Optional[int] = None  # default: the run's eval.samples
    ode_steps: Optional[int] = None  # default: the run's eval.ode_steps
    precision: str = "auto"  # sampling: auto | bf16 | fp32
    device: str = "auto"  # auto: the run's (its eval.device: cuda where available) | cpu | cuda
    show: int = 8  # best rollouts drawn
    seed: int = 0
    out: str = ""  # PNG path, default <run>/plan.png


_COUNTS = {"samples": 1, "ode_steps": 1, "show": 1}  # key -> smallest allowed value
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:nan|inf|infinity)",
                     re.ASCII | re.IGNORECASE)
_SEEDS = 2**63  # torch.Generator.manual_seed takes [0, 2^63)
FLOAT32_MAX = float(torch.finfo(torch.float32).max)


def _start_state(value: Any) -> list[float]:
    """``x0`` as a list of finite floats; ValueError saying what x0 must be."""
    if value is None:
        raise ValueError("ablate plan needs x0=[x,y] (the start position) or x0=[...] (the full state)")
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"x0 must be a list of numbers like [x,y], got {value!r}")
    out = []
    for k, v in enumerate(value):
        if isinstance(v, str) and _NUMBER.fullmatch(v.strip()):
            v = float(v)  # YAML leaves nan and inf as strings
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"x0 must be a list of numbers like [x,y]; x0[{k}] is {v!r}")
        if not math.isfinite(v):
            raise ValueError(f"x0 must be finite; x0[{k}] is {v}")
        if abs(v) > FLOAT32_MAX:  # the planner's dtype: it would become inf, the plans NaN
            raise ValueError(f"x0[{k}] is {v:g}, beyond float32's range (+-{FLOAT32_MAX:.3g})")
        out.append(float(v))
    if not out:
        raise ValueError("x0 is empty; give the start position, e.g. x0=[x,y]")
    return out


def check_config(config: PlanConfig) -> list[float]:
    """Every setting that needs no run folder, before any work; returns x0 as floats. A
    one-line ValueError names the key, its value and what is allowed."""
    for key, least in _COUNTS.items():
        value = getattr(config, key)
        if value is None:  # the run's own setting
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ValueError(f"{key} must be an integer >= {least}, got {value!r}")
    if not 0 <= config.seed < _SEEDS:
        raise ValueError(f"seed must be an integer in [0, 2^63), got {config.seed}")
    if config.precision not in SAMPLING:
        raise ValueError(f"precision must be one of {', '.join(sorted(SAMPLING))}, got {config.precision!r}")
    resolve_device(config.device, "device")  # an unknown name, or cuda without CUDA: refused here
    if not config.run:
        raise ValueError("ablate plan needs run=<run folder>")
    figure_path(config)  # a missing folder for out=, refused before any work
    return _start_state(config.x0)


def figure_path(config: PlanConfig) -> Path:
    """Where the figure goes: ``out`` (a folder: ``plan.png`` in it; no suffix: ``.png`` added,
    as matplotlib would), default ``<run>/plan.png``; its folder must exist."""
    if not config.out:
        return Path(config.run) / "plan.png"
    out = Path(config.out)
    if out.is_dir():
        return out / "plan.png"
    if not out.suffix:
        out = out.with_suffix(".png")
    if not out.parent.is_dir():
        raise ValueError(f"out={config.out}: the folder {out.parent} does not exist")
    return out


def plan(text: str, config: PlanConfig) -> tuple[Path, float, str, dict]:
    """Sample plans, roll them out, draw the best ``show``; returns the PNG, the best
    robustness, what it is of and the seconds spent loading the run (``load``: config,
    weights, env) and planning (``plan``: featurising, sampling, rollouts, scoring).

    Simulated envs (mazes): plans are ranked by their predicted states, the best is executed
    in the simulator and drawn as executed; the robustness returned is the executed one's."""
    x0 = check_config(config)
    formula = parse(text)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ablate.fit import load_run

    loading = time.perf_counter()
    cfg, planner, env = load_run(Path(config.run))
    load_seconds = time.perf_counter() - loading
    samples = config.samples or cfg.eval.samples
    steps = config.ode_steps or cfg.eval.ode_steps
    if config.device != "auto":
        planner = planner.to(resolve_device(config.device, "device"))
    planar = env.scene.dim == 2  # the state starts with the (x, y) the predicates read
    if len(x0) != env.state_dim and not (planar and len(x0) == 2):
        choices = [f"{env.state_dim} numbers (the full state)"]
        if planar:
            choices = ["2 numbers (x, y)"] + (choices if env.state_dim != 2 else [])
        raise ValueError(f"x0 needs {' or '.join(choices)} for {env.name}, got {len(x0)}")
    x0 = torch.tensor(x0 + [0.0] * (env.state_dim - len(x0)), device=planner.device)
    enc = planner.encoder
    start = time.perf_counter()
    cond = enc.to_device(enc.collate([enc.featurize(formula)]))
    generator = torch.Generator(device=planner.device).manual_seed(config.seed)
    dtype = sampling_dtype(config.precision, planner.device)
    controls, predicted = planner.sample(cond, x0, samples, steps, generator=generator, dtype=dtype)
    rank = str(getattr(cfg.eval, "rank", None) or "robustness")  # the run's eval.rank (a run made before it: robustness)
    ranked = rank_plans(formula, env, x0, controls, predicted, rank)  # as ablate eval ranks and scores
    states, order = ranked.planned, ranked.order[: config.show]  # NaN last
    best, executed = best_score(formula, env, x0, controls, predicted, ranked)
    if not math.isfinite(best):
        raise ValueError(f"every plan's robustness is {best} from x0={x0.tolist()}: a start state far outside "
                         f"the {env.name} workspace, or a diverged model; nothing drawn")
    seconds = time.perf_counter() - start
    what = "best robustness"
    if executed is not None:  # the best plan as executed, drawn in place of its plan
        what = "executed robustness"
        states = torch.cat([executed[None], states[order[1:]]])
        order = torch.arange(len(states))
    title = f"{what} {best:.3f} ({'satisfied' if best > 0 else 'violated'})"
    fig, ax = plt.subplots(figsize=(5.6, 5))
    shown = states[order].cpu()
    env.draw(ax, formula, shown, x0=x0.cpu().numpy(), title=title)  # best first
    marks = []
    if planar:  # every path faint, the best drawn over them coloured by time
        for line in ax.get_lines():
            line.set_alpha(0.3)
        marks = highlight(ax, formula, shown[0].numpy())
    fig.text(0.5, -0.01, caption(formula, marks, seconds, samples, steps, best=best, load_seconds=load_seconds),
             ha="center", va="top", fontsize=6.5, family="monospace")
    out = figure_path(config)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out, best, what, {"load": load_seconds, "plan": seconds}
