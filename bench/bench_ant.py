"""AntMaze low-level controller benchmark: success rate and seconds per 512-step demonstration.

    python bench/bench_ant.py [--policy-tasks 100] [--mppi-tasks 6] [--steps 512] [--max-cells 8]

Tasks: random distinct free start/goal cells of the large maze whose 4-neighbour A* path
(``envs.maze.MazeGrid.astar``) is at most
``--max-cells`` moves; the ant starts upright at the start cell centre and follows the path's
cell centres (switch within 0.45 m); success = final torso position within 0.45 m of the
goal centre after exactly ``--steps`` env steps without ever flipping over (a run that flips is
not kept as a demonstration, even if the ant rights itself and arrives). The same task list
(seeded) is used for both controllers (MPPI gets its first ``--mppi-tasks``). Prints success,
flip rate, median and mean seconds per demonstration, demonstrations per second on this core
(tasks / total seconds), the share of steps the policy's MPPI guard took, and success by path
length.
Run single-threaded (OMP_NUM_THREADS=1) for per-core figures.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from envs.ant_control import follow_waypoints, make_ant_sim, make_controller
from envs.maze import MazeGrid


def sample_tasks(sim, n: int, max_cells: int, rng) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` (start xy (2,), waypoints (K, 2)) tasks: distinct free cells <= max_cells moves apart."""
    grid = MazeGrid(layout=tuple(map(tuple, sim.maze.maze_map)))
    cells, tasks = grid.free_cells, []
    while len(tasks) < n:
        a, b = (cells[i] for i in rng.choice(len(cells), 2, replace=False))
        path = grid.astar(a, b)
        if path is not None and len(path) - 1 <= max_cells:
            centres = np.array([sim.maze.cell_rowcol_to_xy(np.array(c)) for c in path])
            tasks.append((centres[0], centres[1:]))
    return tasks


def run(name: str, sim, tasks, steps: int, weights=None, gain=None, lookahead=None,
        guard_up=None) -> list[dict]:
    if name == "policy" and any(v is not None for v in (weights, gain, lookahead, guard_up)):
        from envs.ant_control.policy import WEIGHTS, MLPPolicy

        controller = MLPPolicy.load(weights or WEIGHTS, gain=gain, lookahead=lookahead, guard_up=guard_up)
    else:
        controller = make_controller(name)
    rows = []
    for start, wps in tasks:
        sim.reset_to(start)
        t = time.perf_counter()
        out = follow_waypoints(sim, controller, wps, steps)
        rows.append({"seconds": time.perf_counter() - t, "reached": out["reached"],
                     "flipped": out["flipped"], "success": out["success"], "cells": len(wps)})
    guarded = getattr(controller, "guard_steps", None)
    if guarded is not None and controller.steps:
        print(f"{name:>6}: MPPI guard acted on {guarded}/{controller.steps} steps "
              f"({guarded / controller.steps:.1%}, guard_up {controller.guard_up})")
    return rows


def report(name: str, rows: list[dict]) -> None:
    n = len(rows)
    seconds = [r["seconds"] for r in rows]
    success = [r["success"] for r in rows]
    ok, reached = sum(success), sum(r["reached"] for r in rows)
    flips = sum(r["flipped"] for r in rows)
    print(f"{name:>6}: success {ok}/{n} = {ok / n:.1%} (reached {reached}, flipped {flips}), "
          f"median {statistics.median(seconds):.2f} s/demo, mean {statistics.mean(seconds):.2f}, "
          f"{n / sum(seconds):.2f} demos/s/core")
    by_len: dict[int, list[bool]] = {}
    for r, s in zip(rows, success):
        by_len.setdefault(r["cells"], []).append(s)
    print("        by path length (cells): " + ", ".join(
        f"{k}: {sum(v)}/{len(v)}" for k, v in sorted(by_len.items())))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy-tasks", type=int, default=100)
    ap.add_argument("--mppi-tasks", type=int, default=6)
    ap.add_argument("--steps", type=int, default=512)
    ap.add_argument("--max-cells", type=int, default=8)
    ap.add_argument("--seed", type=int, default=123)
    ap.add_argument("--weights", default=None, help="policy weights (.npz); default: the shipped ones")
    ap.add_argument("--gain", type=float, default=None,
                    help="override the policy's output gain (default: the weights file's)")
    ap.add_argument("--lookahead", type=float, default=None,
                    help="override the policy's waypoint lookahead in metres (default: the file's)")
    ap.add_argument("--guard-up", type=float, default=None,
                    help="override the policy's MPPI guard threshold (up-axis z; < 0 = off; "
                         "default: the weights file's)")
    args = ap.parse_args()
    sim = make_ant_sim(seed=args.seed)
    try:
        rng = np.random.default_rng(args.seed)
        n = max(args.policy_tasks, args.mppi_tasks)
        tasks = sample_tasks(sim, n, args.max_cells, rng)
        print(f"{args.steps}-step A* tasks in AntMaze_Large-v5, paths of 1-{args.max_cells} cells")
        if args.policy_tasks:
            report("policy", run("policy", sim, tasks[: args.policy_tasks], args.steps, args.weights,
                                     args.gain, args.lookahead, args.guard_up))
        if args.mppi_tasks:
            report("mppi", run("mppi", sim, tasks[: args.mppi_tasks], args.steps))
    finally:
        sim.close()


if __name__ == "__main__":
    main()
