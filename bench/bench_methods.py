"""Runtime per specification of every planning method, on the same specifications, measured
in one process one method after another (the eval protocol's clock: featurising to the last
exact score), so that the ratios to Grad are comparable.

    python bench/bench_methods.py --specs 16 --repeats 3 [--data DIR] [--run NAME=RUN_DIR:KEY=V,KEY=V ...]
        [--method NAME=METHOD:KEY=V,...] [--device auto|cpu|cuda]

``--run`` adds a trained run with eval settings, e.g.
``--run "flow10+refine=~/.cache/ablate/runs/gcn-flow-linear-cpu-s0:ode_steps=10,refine_steps=30"``;
``--method`` a classical method with its own settings, e.g. ``--method "grad+stop=grad:stop_rho=0.05"``.
Prints, per method, the median over repeats of the median seconds per specification, the
satisfaction rate on these specifications, the ratio to Grad's runtime, and the median number
of gradient steps on smooth robustness per specification (Grad's, refinement's; 0 where
refinement was skipped; "-" for a method that takes none). ``--device`` (auto: CUDA where
available): where every method runs (the classical ones as ``ablate eval device=...`` runs them,
trained runs moved there); the eval protocol's clock synchronises CUDA before each reading.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import torch


def entry(spec: str) -> tuple[str, str, list[str]]:
    """``NAME=TARGET[:key=value,...]`` -> (name, target, settings)."""
    name, _, rest = spec.partition("=")
    target, _, settings = rest.partition(":")
    return name, target, [s for s in settings.split(",") if s]


def methods(args, env, device):
    from ablate.config import apply_overrides
    from ablate.config import compose_eval
    from ablate.fit import learned_config, load_run
    from ablate.methods import make
    from ablate.methods.learned import Learned

    out = {name: make(name, env) for name in ("grad_lite", "grad", "cem")}
    for name, method, settings in map(entry, args.method):
        defaults = make(method, env).config  # an unknown method name is reported here
        out[name] = make(method, env, config=apply_overrides(defaults, settings))
    for name, folder, settings in map(entry, args.run):
        cfg, planner, _ = load_run(Path(folder).expanduser())
        out[name] = Learned(env, planner.to(device).eval(), learned_config(compose_eval(cfg, settings).eval))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--split", default="val")
    parser.add_argument("--data", default="", help="a dataset folder (default: the built-in Linear one)")
    parser.add_argument("--run", action="append", default=[], help="NAME=RUN_DIR[:key=value,...]")
    parser.add_argument("--method", action="append", default=[], help="NAME=METHOD[:key=value,...]")
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    args = parser.parse_args()

    import contextlib

    import envs
    from ablate.data.generate import DataConfig, run
    from ablate.data.shards import load_dataset
    from ablate.evaluate import eval_specs, evaluate, summarize
    from ablate.method_eval import on_device
    from ablate.solver import resolve_device

    device = resolve_device(args.device, "--device")
    manifest, specs, demos = load_dataset(args.data or run(DataConfig(), progress=False))
    env = envs.make(manifest["settings"]["env"])
    items = eval_specs(specs, demos, args.split, args.specs)
    results = {}
    for name, method in methods(args, env, device).items():
        # a trained run is where its planner is; a classical method is placed (as ablate eval does)
        place = contextlib.nullcontext() if hasattr(method, "planner") else on_device(method, device)
        with place:
            medians, rates, steps = timed(method, env, items, args, evaluate, summarize)
        iterations = "-" if steps[0] is None else f"{statistics.median(steps):g}"
        results[name] = (statistics.median(medians), statistics.median(rates), iterations)
        print(f"{name}: {results[name][0]:.4f} s/spec median, satisfaction {results[name][1]:.3f}, "
              f"gradient steps {iterations}", flush=True)
    grad = results["grad"][0]
    where = f"torch threads {torch.get_num_threads()}" if device.type == "cpu" else torch.cuda.get_device_name(device)
    print(f"\n{args.specs} {args.split} specifications, {args.repeats} repeats, {device.type} ({where})")
    print("| method | median s/spec | x Grad's runtime | satisfaction | median gradient steps |\n|---|---|---|---|---|")
    for name, (seconds, rate, iterations) in results.items():
        print(f"| {name} | {seconds:.4f} | {seconds / grad:.2f} | {rate:.3f} | {iterations} |")


def timed(method, env, items, args, evaluate, summarize):
    """Per repeat: the median seconds per specification, the satisfaction rate, the median steps."""
    evaluate(method, env, items[:1], progress=False)  # warm-up
    medians, rates, steps = [], [], []
    for _ in range(args.repeats):
        rows = evaluate(method, env, items, progress=False)
        medians.append(statistics.median(r["seconds"] for r in rows))
        rates.append(sum(r["satisfied"] for r in rows) / len(rows))
        steps.append(summarize(rows)[args.split]["solver_iterations_median"])
    return medians, rates, steps


if __name__ == "__main__":
    main()
