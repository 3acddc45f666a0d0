"""Why a maze planner's plans satisfy but their executions do not: for the first N val
specifications of a trained run, sample as ``ablate eval`` does, take the plan it would
execute (best predicted-states robustness), execute it, and print per specification and in
median: the planned path's longest step and the demonstrations' (the simulator caps the speed),
the share of planned positions inside wall cells, the mismatch between the planned velocities
and the planned positions' differences (PointMaze; AntMaze stores no velocities), the
tracking error of the execution (mean and max), and both robustness values. The measures
are :mod:`ablate.plan_quality`'s, as ``ablate eval`` records them per specification.

    python tools/plan_gap.py RUN [--specs 16] [--samples 256] [--ode-steps 10] [--split val]
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import numpy as np
import torch

from ablate.data.shards import load_dataset
from ablate.evaluate import best_score, eval_specs, rank_plans
from ablate.factory import dataset_root
from ablate.fit import load_run
from ablate.plan_quality import plan_quality
from ablate.stl import parse


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path)
    p.add_argument("--specs", type=int, default=16)
    p.add_argument("--samples", type=int, default=256)
    p.add_argument("--ode-steps", type=int, default=10)
    p.add_argument("--split", default="val")
    args = p.parse_args()
    cfg, planner, env = load_run(args.run)
    _, specs, demos = load_dataset(dataset_root(cfg))
    demo_step = np.linalg.norm(np.diff(demos["states"][:, :, :2], axis=1), axis=-1)
    print(f"demonstrations: longest step {demo_step.max():.4f}, median step {np.median(demo_step):.4f}")
    enc, rows = planner.encoder, []
    for item in eval_specs(specs, demos, args.split, args.specs):
        formula = parse(item.formula)
        x0 = torch.as_tensor(item.x0, dtype=torch.float32)
        cond = enc.to_device(enc.collate([enc.featurize(formula)]))
        generator = torch.Generator().manual_seed(item.index)
        with torch.no_grad():
            controls, predicted = planner.sample(cond, x0, args.samples, args.ode_steps, generator=generator)
        ranked = rank_plans(formula, env, x0, controls, predicted)
        rho_exec, executed = best_score(formula, env, x0, controls, predicted, ranked)  # as ablate eval scores it
        plan = predicted[ranked.best]
        xy = plan[:, :2].numpy()
        quality = plan_quality(env, formula, plan, executed)  # as ablate eval records it
        rows.append({
            "spec": item.index, "template": item.template,
            "rho_plan": ranked.rho[ranked.best].item(),
            "rho_exec": rho_exec,
            "longest_step": quality["plan_longest_step"], "in_walls": quality["plan_in_obstacles"],
            "track_error": quality["plan_gap_mean"], "track_error_max": quality["plan_gap_max"],
            "start_error": float(np.linalg.norm(xy[0] - item.x0[:2])),
        })
        if plan.shape[1] >= 4:  # PointMaze stores vx, vy; AntMaze stores xy only
            gap = np.linalg.norm(np.diff(xy, axis=0) / env.dt - plan[:-1, 2:4].numpy(), axis=-1)
            rows[-1]["velocity_gap"] = float(np.median(gap))
        print("  ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in rows[-1].items()),
              flush=True)
    print("median: " + "  ".join(f"{k} {statistics.median(r[k] for r in rows):.3f}" for k in rows[0]
                                 if k not in ("spec", "template")))


if __name__ == "__main__":
    main()
