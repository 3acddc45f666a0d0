"""How many of Panda's sequential specifications no arm motion can satisfy: a speed bound.

    python tools/panda_sequential.py [DATASET]   # default $ABLATE_HOME/data/panda-n4000-d2-s0

A sequential specification ``F[a1,b1](O_1 & F[a2,b2](O_2 & ...))`` asks for O_{k+1} at most
b_{k+1} steps after O_k. The end effector moves at most ``v`` STL units a step, where ``v`` is
the largest ``dt * sum_i |dp/dq_i|`` (joint speeds at their 1 rad/s limit, each joint's
column of the position Jacobian) over ``--samples`` joint configurations drawn uniformly in
the joint limits, times ``--margin``. A leg whose two cubes' closest points lie further apart
than ``b * v`` cannot be run in time, so its specification is infeasible by construction. The
check counts those per goal count, beside the generator's solved rate; a solved
specification flagged infeasible would mean the bound is wrong, so that count is printed too.
The first leg (from the start) is not checked: the count is a lower bound. The
demonstrations' own steps are printed beside the bound. One torch thread;
a tool like ``bench/``: nothing imports it.
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

import envs
from ablate.data.shards import load_dataset
from ablate.naming import ablate_home
from ablate.stl import parse
from ablate.stl.formula import Always, And, Cube, Eventually
from ablate.stl.templates import TEMPLATES
from envs.panda import Q_LOWER, Q_UPPER


def step_bound(samples: int, seed: int = 0) -> float:
    """Largest end-effector displacement a step (STL units) over sampled configurations."""
    env = envs.make("panda")
    lower, upper = torch.tensor(Q_LOWER), torch.tensor(Q_UPPER)
    q = lower + (upper - lower) * torch.rand(samples, 7, generator=torch.Generator().manual_seed(seed))
    jac = torch.autograd.functional.jacobian(lambda x: env.positions(x[:, None])[:, 0].sum(0), q)  # (3, S, 7)
    speed = jac.norm(dim=0).mul(torch.tensor(env.control_limit)).sum(-1)  # (S,) units per second
    return float(speed.max()) * env.dt


def legs(formula) -> list[tuple[Cube, Cube, int]]:
    """(goal k, goal k + 1, most steps between them) along a sequential chain."""
    node = formula if isinstance(formula, Eventually) else next(a for a in formula.args if isinstance(a, Eventually))
    chain = []  # (goal, b) from the outermost
    while True:
        body = node.child
        if isinstance(body, And):
            goal = next(a for a in body.args if isinstance(a, Cube))
            chain.append((goal, node.b))
            node = next(a for a in body.args if isinstance(a, Eventually))
            continue
        chain.append((body.child if isinstance(body, Always) else body, node.b))
        break
    return [(chain[k][0], chain[k + 1][0], chain[k + 1][1]) for k in range(len(chain) - 1)]


def gap(a: Cube, b: Cube) -> float:
    """Distance between the closest points of two axis-aligned cubes."""
    per_axis = [max(0.0, abs(p - q) - (a.side + b.side) / 2) for p, q in zip(a.center, b.center)]
    return math.hypot(*per_axis)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", nargs="?", default=str(ablate_home() / "data" / "panda-n4000-d2-s0"))
    parser.add_argument("--samples", type=int, default=20000)
    parser.add_argument("--margin", type=float, default=1.2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    v = step_bound(args.samples) * args.margin
    print(f"end-effector bound: {v:.3f} units ({v * 0.1:.3f} m) a step, margin {args.margin} included")
    _, specs, demos = load_dataset(Path(args.dataset))
    with torch.no_grad():
        xyz = envs.make("panda").positions(torch.from_numpy(demos["states"]).float())  # (D, T + 1, 3)
    steps = xyz.diff(dim=1).norm(dim=-1).flatten().numpy()
    print(f"the demonstrations' steps: median {np.median(steps):.3f}, 99.9th percentile "
          f"{np.quantile(steps, 0.999):.3f}, largest {steps.max():.3f} units")
    counts = defaultdict(lambda: np.zeros(4, int))  # specs, solved, infeasible, solved and infeasible
    for text, template, n_demos in zip(specs["formula"], specs["template"], specs["n_demos"]):
        if TEMPLATES[template] != "sequential":
            continue
        chain = legs(parse(str(text)))
        infeasible = any(gap(a, b) > steps * v for a, b, steps in chain)
        counts[len(chain) + 1] += [1, n_demos > 0, infeasible, infeasible and n_demos > 0]
    print(f"{'goals':>5} {'specs':>6} {'solved':>7} {'infeasible':>11} {'solved+infeasible':>18}")
    for goals, (n, solved, bad, both) in sorted(counts.items()):
        print(f"{goals:>5} {n:>6} {solved / n:>7.2f} {bad / n:>11.2f} {both:>18}")


if __name__ == "__main__":
    main()
