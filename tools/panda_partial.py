"""Why Panda's partial-order specifications go unsolved: each failing ``!p U q`` clause split
into its two halves on the solver's best trajectory.

    python tools/panda_partial.py [--specs 12] [key=value ...]   # SolverConfig overrides

Draws ``--specs`` partial-order tasks as the data generator does (seed 0, spec ids 3, 7, ...),
solves them with the generator's Panda settings (``Env.solver_defaults``; ``init_scale=0.1
init_knots=0`` gives the settings before the smooth large init), and for
each violated Until prints its robustness, that of reaching q at all (``F[0,T] q``) and that of
never entering p (``G[0,T] !p``). q reached but p grazed (both near 0) means the solver visits
the goals in the wrong order; q not reached is a reach failure. One torch thread; a tool like
``bench/``: nothing imports it.
"""

from __future__ import annotations

import argparse
import functools
from dataclasses import replace

import numpy as np
import torch

import envs
from ablate.data.generate import DataConfig, env_defaults, solve
from ablate.stl.formula import Always, And, Eventually, Until
from ablate.stl.robustness import robustness


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", type=int, default=12)
    parser.add_argument("overrides", nargs="*", help="SolverConfig fields, e.g. iterations=300")
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = envs.make("panda")
    config = env_defaults(DataConfig(env="panda", workers=1)).solver_config()  # the generator's
    config = replace(config, **{k: type(getattr(config, k))(v) for k, v in (o.split("=", 1) for o in args.overrides)})
    ids = [3 + 4 * i for i in range(args.specs)]  # the partial template's spec ids
    rngs = [np.random.default_rng([0, i]) for i in ids]
    tasks = [env.sample_task("partial", r) for r in rngs]
    tasks, sol = env.demonstrate(tasks, rngs, config, functools.partial(solve, device=torch.device("cpu")))
    T, solved = env.horizon - 1, 0
    for s, task in enumerate(tasks):
        best = int(sol.robustness[s].argmax())
        pos = env.positions(sol.states[s, best][None])
        solved += sol.robustness[s, best].item() > 0
        clauses = task.formula.args if isinstance(task.formula, And) else (task.formula,)
        for c in clauses:
            if isinstance(c, Until) and (rho := robustness(c, pos).item()) < 0:
                reach = robustness(Eventually(0, T, c.right), pos).item()
                avoid = robustness(Always(0, T, c.left), pos).item()
                print(f"spec {ids[s]}: !p U q {rho:+.3f} | F q {reach:+.3f} | G !p {avoid:+.3f}")
    print(f"solved {solved} of {len(tasks)}")


if __name__ == "__main__":
    main()
