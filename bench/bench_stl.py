"""STL robustness benchmark: ablate (exact, smooth+grad, many formulas) against rtamt.

    python bench/bench_stl.py [--repeats 7]

Prints a table of medians over repeats; rtamt (discrete-time offline monitor, one trajectory
per call) is measured in the same run on the same trajectories, and its values are checked
against ablate's. Not a test: figures depend on the machine.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from ablate.stl import Circle, batch_robustness, parse, signal
from ablate.stl.templates import TEMPLATES, SceneConfig, sample_template

FORMULA = (
    "G[0,63] !circle(0.5,0.5,0.2) & "
    "F[10,40] (circle(0.2,0.8,0.15) & F[0,10] G[0,5] circle(0.8,0.2,0.15))"
)
RTAMT_SPEC = (
    "out = (always[0:63](not(p0 >= 0))) and "
    "(eventually[10:40]((p1 >= 0) and eventually[0:10](always[0:5](p2 >= 0))))"
)


def median_seconds(fn, repeats: int, inner: int = 1) -> float:
    """Median wall time of ``fn`` over ``repeats`` runs of ``inner`` calls, per call."""
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - start) / inner)
    return statistics.median(times)


def rtamt_monitor():
    import rtamt

    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in ("p0", "p1", "p2", "out"):
        spec.declare_var(name, "float")
    spec.spec = RTAMT_SPEC
    spec.parse()
    return spec


def rtamt_robustness(spec, pos: np.ndarray) -> np.ndarray:
    """rtamt on each trajectory (predicate margins computed here, in numpy): (n,)."""
    atoms = [Circle(0.5, 0.5, 0.2), Circle(0.2, 0.8, 0.15), Circle(0.8, 0.2, 0.15)]
    out = []
    for traj in pos:
        data = {"time": list(range(traj.shape[0]))}
        for k, a in enumerate(atoms):
            data[f"p{k}"] = (a.r - np.linalg.norm(traj - np.array(a.center), axis=-1)).tolist()
        out.append(spec.evaluate(data)[0][1])
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--rtamt-trajectories", type=int, default=64)
    args = parser.parse_args()
    torch.manual_seed(0)
    formula = parse(FORMULA)
    pos = torch.rand(1024, 64, 2)
    rows: list[tuple[str, float, str]] = []

    exact = median_seconds(lambda: formula.robustness(pos), args.repeats, inner=20)
    rows.append(("exact forward, 1024 x 64 steps, float32", 1024 / exact, "traj/s"))
    every = median_seconds(lambda: signal(formula, pos), args.repeats, inner=20)
    rows.append(("exact forward at all 64 steps (like rtamt)", 1024 / every, "traj/s"))

    leaf = pos.clone().requires_grad_()

    def smooth_step():
        leaf.grad = None
        formula.robustness(leaf, tau=50.0).sum().backward()

    smooth = median_seconds(smooth_step, args.repeats, inner=10)
    rows.append(("smooth forward+backward (tau 50), float32", 1024 / smooth, "traj/s"))

    spec = rtamt_monitor()
    sub = pos[: args.rtamt_trajectories].double()
    rt_values = rtamt_robustness(spec, sub.numpy())
    ours = formula.robustness(sub).numpy()
    max_diff = float(np.max(np.abs(rt_values - ours)))
    rt = median_seconds(lambda: rtamt_robustness(spec, sub.numpy()), max(3, args.repeats // 2))
    rt_rate = len(sub) / rt
    rows.append((f"rtamt offline, {len(sub)} trajectories (one per call)", rt_rate, "traj/s"))

    rng = np.random.default_rng(0)
    scene = SceneConfig()
    formulas = [sample_template(TEMPLATES[i % 4], scene, rng).formula for i in range(256)]
    many_pos = torch.rand(256, 1024, 64, 2) * 10 - 5
    many = median_seconds(lambda: batch_robustness(formulas, many_pos), max(3, args.repeats // 2))
    rows.append(("256 template formulas x 1024 traj, exact", many, "s"))

    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; medians of {args.repeats} repeats")
    print(f"formula: {FORMULA}")
    print(f"| {'measurement':<52} | {'value':>12} | unit   |")
    print(f"|{'-' * 54}|{'-' * 14}|--------|")
    for name, value, unit in rows:
        print(f"| {name:<52} | {value:>12,.3f} | {unit:<6} |" if unit == "s"
              else f"| {name:<52} | {value:>12,.0f} | {unit:<6} |")
    print(f"exact / rtamt: {1024 / exact / rt_rate:,.0f}x   "
          f"smooth+grad / rtamt: {1024 / smooth / rt_rate:,.0f}x")
    print(f"max |ablate - rtamt| on {len(sub)} trajectories (float64): {max_diff:.2e}")


if __name__ == "__main__":
    main()
