"""Panda benchmark: forward kinematics, demonstrations, and the classical planners.

    python bench/bench_panda.py [--repeats 5] [--specs 32] [--plan-specs 4]

1. FK throughput (configurations per second, float32, forward and forward+backward) of
   ``envs.panda.frame_positions`` against pytorch-kinematics' ``forward_kinematics_tensor``
   (the baseline, measured in the same run on the same configurations);
2. demonstrations: ``--specs`` specifications (a quarter per template) solved as one shard by
   the data generator (``generate_shard``: early stop at 2 demos, feasibility filter), with
   the solver's defaults (8 starts x 8 inits, early stop at robustness 0.25), with 4 x 4,
   with 4 x 4 stopping at 0.1, that with initial controls 10x larger (init_scale 1.0), and
   that with the large init drawn as a smooth curve through 8 knots (Panda's ``solver_defaults``);
   solved specifications per second, the solve rate per template and the demonstrations'
   mean step-to-step control change (smoothness); ``--demos-only`` runs this part alone;
3. Grad-lite / Grad / CEM at the paper's Panda iterations (50 / 150 / 200), seconds per
   specification (the eval protocol's clock) and satisfaction on ``--plan-specs``
   specifications.

One torch thread throughout, on the CPU (also on a machine with a GPU). Not a test: figures
depend on the machine.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

import numpy as np
import torch

import envs
from ablate.data.generate import DataConfig, generate_shard
from ablate.evaluate import EvalSpec, evaluate
from ablate.methods import make
from ablate.solver import SolverConfig
from ablate.stl.templates import TEMPLATES
from envs.panda import Q_LOWER, Q_UPPER, frame_positions, pk_frame_positions
from timing import median_seconds  # bench/timing.py (python bench/... puts bench/ on the path)


def fk_speed(fk, q: torch.Tensor, repeats: int) -> tuple[float, float]:
    """Configurations per second of ``fk`` on q (N, 7): forward, and forward+backward."""
    fwd = median_seconds(lambda: fk(q), repeats)
    leaf = q.clone().requires_grad_()

    def step():
        leaf.grad = None
        fk(leaf)[..., -1, :].sum().backward()

    return len(q) / fwd, len(q) / median_seconds(step, repeats)


def fk_rows(repeats: int) -> list[tuple[str, float, str]]:
    n = 64 * 65
    lower, upper = torch.tensor(Q_LOWER), torch.tensor(Q_UPPER)
    q = lower + (upper - lower) * torch.rand(n, 7, generator=torch.Generator().manual_seed(0))
    rows = []
    for name, fk in (("ours", frame_positions), ("pytorch-kinematics", pk_frame_positions)):
        fwd, both = fk_speed(fk, q, repeats)
        rows += [(f"FK {name}, forward, {n} configs", fwd, "cfg/s"),
                 (f"FK {name}, forward+backward, {n} configs", both, "cfg/s")]
    return rows


def demo_rows(specs: int) -> tuple[list[tuple[str, float, str]], list[str]]:
    rows, lines = [], []
    settings = ((8, 8, 0.25, 0.1, 0), (4, 4, 0.25, 0.1, 0), (4, 4, 0.1, 0.1, 0), (4, 4, 0.1, 1.0, 0),
                (4, 4, 0.1, 1.0, 8))  # the last: Panda's solver_defaults
    for starts, inits, stop_rho, init_scale, init_knots in settings:
        solver = SolverConfig(starts=starts, inits=inits, stop_rho=stop_rho, init_scale=init_scale, init_knots=init_knots)
        config = DataConfig(env="panda", n_specs=specs, shard_size=specs, workers=1, device="cpu", solver=solver)
        start = time.perf_counter()
        shard = generate_shard(config, 0)
        seconds = time.perf_counter() - start
        solved = shard.specs["n_demos"] > 0
        tag = f"{starts} x {inits} inits, stop_rho {stop_rho}, init_scale {init_scale}, init_knots {init_knots}"
        rows += [(f"demos, {specs} specs, {tag}: time", seconds, "s"),
                 (f"demos, {specs} specs, {tag}: solved specs", solved.sum() / seconds, "spec/s"),
                 (f"demos, {specs} specs, {tag}: demos", len(shard.demos["spec_index"]) / seconds, "demo/s")]
        rates = ", ".join(f"{t} {solved[shard.specs['template'] == k].mean():.2f}" for k, t in enumerate(TEMPLATES))
        jerk = np.abs(np.diff(shard.demos["controls"], axis=1)).mean() if len(shard.demos["controls"]) else float("nan")
        lines.append(f"solve rate ({tag}): all {solved.mean():.2f}; {rates}; "
                     f"mean |u_t+1 - u_t| of the demos {jerk:.3f} rad/s")
    return rows, lines


def plan_rows(n: int) -> list[tuple[str, float, str]]:
    env = envs.make("panda")
    items = []
    for i in range(n):
        rng = np.random.default_rng([7, i])
        task = env.sample_task(TEMPLATES[i % len(TEMPLATES)], rng)
        items.append(EvalSpec(i, str(task.formula), i % len(TEMPLATES), "val", task.x0.astype(np.float32)))
    rows = []
    for name, iterations in (("grad_lite", 50), ("grad", 150), ("cem", 200)):
        method = make(name, env)
        method.config = replace(method.config, iterations=iterations)
        result = evaluate(method, env, items, progress=False)
        seconds = statistics.median(r["seconds"] for r in result)
        satisfied = np.mean([r["satisfied"] for r in result])
        rows += [(f"{name} ({iterations} it), {n} specs: median time", seconds, "s/spec"),
                 (f"{name} ({iterations} it), {n} specs: satisfied", satisfied, "share")]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--specs", type=int, default=32)
    parser.add_argument("--plan-specs", type=int, default=4)
    parser.add_argument("--demos-only", action="store_true", help="only part 2, the demonstrations")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    if args.demos_only:
        rows, lines = demo_rows(args.specs)
        for name, value, unit in rows:
            print(f"{name}: {value:.3f} {unit}")
        for line in lines:
            print(line)
        return
    rows = fk_rows(args.repeats)
    ours, theirs = rows[0][1], rows[2][1]
    ours_bw, theirs_bw = rows[1][1], rows[3][1]
    demos, lines = demo_rows(args.specs)
    rows += demos + plan_rows(args.plan_specs)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread; FK: medians of {args.repeats} repeats")
    print(f"| {'measurement':<58} | {'value':>12} | unit   |")
    print(f"|{'-' * 60}|{'-' * 14}|--------|")
    for name, value, unit in rows:
        fmt = ",.0f" if unit == "cfg/s" else ",.3f"
        print(f"| {name:<58} | {value:>12{fmt}} | {unit:<6} |")
    print(f"FK ours / pytorch-kinematics: forward {ours / theirs:.1f}x, forward+backward {ours_bw / theirs_bw:.1f}x")
    for line in lines:
        print(line)


if __name__ == "__main__":
    main()
