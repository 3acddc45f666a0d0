"""STL robustness benchmark: ablate (exact, smooth+grad, many formulas) against rtamt.

    python bench/bench_stl.py [--repeats 7] [--device auto|cpu|cuda] [--sizes 8192 65536]
        [--no-rtamt] [--json FILE]

Prints a table of medians over repeats; rtamt (discrete-time offline monitor, one trajectory
per call, on the CPU) is measured in the same run on the same trajectories, and its values are
checked against ablate's (skipped with ``--no-rtamt``, or where rtamt is not installed).
``--device``: where ablate's robustness runs (auto: CUDA where available); on CUDA the clock
is read after ``torch.cuda.synchronize()``. ``--sizes``: exact-forward throughput at these
trajectory counts too (e.g. 8192 16384 32768 65536 on a GPU). ``--json``: the rows as JSON.
Not a test: figures depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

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


def sync(device: torch.device) -> None:
    """Wait for the device's queued work (CUDA runs asynchronously): before reading the clock."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def median_seconds(fn, repeats: int, inner: int = 1, device: torch.device = torch.device("cpu")) -> float:
    """Median wall time of ``fn`` over ``repeats`` runs of ``inner`` calls, per call."""
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        sync(device)
        start = time.perf_counter()
        for _ in range(inner):
            fn()
        sync(device)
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
    parser.add_argument("--no-rtamt", action="store_true", help="leave out the rtamt baseline")
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    parser.add_argument("--sizes", type=int, nargs="*", default=[],
                        help="also the exact forward at these trajectory counts (64 steps)")
    parser.add_argument("--many-formulas", type=int, default=256, help="formulas of the batched measurement")
    parser.add_argument("--json", default="", help="write the rows here as JSON")
    args = parser.parse_args()
    from ablate.solver import resolve_device

    device = resolve_device(args.device, "--device")
    torch.manual_seed(0)
    formula = parse(FORMULA)
    pos = torch.rand(1024, 64, 2).to(device)  # drawn on the CPU: the same numbers on every device
    rows: list[tuple[str, float, str]] = []

    def timed(fn, repeats, inner=1):
        return median_seconds(fn, repeats, inner, device)

    exact = timed(lambda: formula.robustness(pos), args.repeats, inner=20)
    rows.append(("exact forward, 1024 x 64 steps, float32", 1024 / exact, "traj/s"))
    for n in args.sizes:
        big = torch.rand(n, 64, 2).to(device)
        seconds = timed(lambda: formula.robustness(big), args.repeats, inner=5)
        rows.append((f"exact forward, {n} x 64 steps, float32", n / seconds, "traj/s"))
        del big
    every = timed(lambda: signal(formula, pos), args.repeats, inner=20)
    rows.append(("exact forward at all 64 steps (like rtamt)", 1024 / every, "traj/s"))

    leaf = pos.clone().requires_grad_()

    def smooth_step():
        leaf.grad = None
        formula.robustness(leaf, tau=50.0).sum().backward()

    smooth = timed(smooth_step, args.repeats, inner=10)
    rows.append(("smooth forward+backward (tau 50), float32", 1024 / smooth, "traj/s"))

    rt_rate, max_diff, sub = None, None, pos[: args.rtamt_trajectories].double().cpu()
    if not args.no_rtamt:
        try:
            spec = rtamt_monitor()
        except ImportError:
            print("rtamt is not installed: its baseline is left out")
        else:
            rt_values = rtamt_robustness(spec, sub.numpy())
            ours = formula.robustness(sub.to(device)).cpu().numpy()
            max_diff = float(np.max(np.abs(rt_values - ours)))
            rt = median_seconds(lambda: rtamt_robustness(spec, sub.numpy()), max(3, args.repeats // 2))
            rt_rate = len(sub) / rt
            rows.append((f"rtamt offline, {len(sub)} trajectories (one per call)", rt_rate, "traj/s"))

    rng = np.random.default_rng(0)
    scene = SceneConfig()
    count = args.many_formulas
    formulas = [sample_template(TEMPLATES[i % 4], scene, rng).formula for i in range(count)]
    many_pos = (torch.rand(count, 1024, 64, 2) * 10 - 5).to(device)
    many = timed(lambda: batch_robustness(formulas, many_pos), max(3, args.repeats // 2))
    rows.append((f"{count} template formulas x 1024 traj, exact", many, "s"))

    threads = f"{torch.get_num_threads()} threads" if device.type == "cpu" else torch.cuda.get_device_name(device)
    print(f"torch {torch.__version__}, {device.type} ({threads}); medians of {args.repeats} repeats")
    print(f"formula: {FORMULA}")
    print(f"| {'measurement':<52} | {'value':>12} | unit   |")
    print(f"|{'-' * 54}|{'-' * 14}|--------|")
    for name, value, unit in rows:
        print(f"| {name:<52} | {value:>12,.3f} | {unit:<6} |" if unit == "s"
              else f"| {name:<52} | {value:>12,.0f} | {unit:<6} |")
    if rt_rate is not None:
        print(f"exact / rtamt: {1024 / exact / rt_rate:,.0f}x   "
              f"smooth+grad / rtamt: {1024 / smooth / rt_rate:,.0f}x")
        print(f"max |ablate - rtamt| on {len(sub)} trajectories (float64): {max_diff:.2e}")
    if args.json:
        Path(args.json).write_text(json.dumps(
            [{"measurement": f"STL {name} ({device.type})", "value": value, "unit": unit}
             for name, value, unit in rows], indent=1) + "\n")


if __name__ == "__main__":
    main()
