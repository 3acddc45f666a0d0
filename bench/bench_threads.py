"""Two processes sharing the CPU: torch threads per process, before and after ``ablate.threads``.

    python bench/bench_threads.py [--data DIR] [--repeats 5] [--json FILE]

Workloads (the default config: gcn + flow, U-Net width 16, Linear; weights untrained, which
costs the same): ``train``, one training step at batch 256 (forward, backward, Adam), and
``eval``, one specification of ``ablate eval`` (1024 samples, 10 Euler steps, rollouts, exact
robustness, best kept). Each is timed in four situations, each process a fresh one:

- alone with every core as threads (torch's default, and ``threads: auto`` when alone);
- alone with 1 thread;
- two at once with every core as threads each: what ``ablate sweep --workers 2`` started
  before the cores were split (and what two commands started by hand still do unless told
  ``--threads``);
- two at once with an equal share each (``ablate.threads.share``): the sweep's workers now.

Reported: the median seconds per step / specification of each process (medians over
``--repeats`` timings of 4 steps or 2 specifications each), and the throughput of the whole
machine (steps or specifications per second, all processes together). Run it alone: anything
else on the CPU is counted as part of the sharing.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def measure(kind: str, threads: int, repeats: int, data: str) -> dict:
    """In the child: ``repeats`` timings of the workload with ``threads`` torch threads."""
    import torch

    torch.set_num_threads(threads)
    from ablate.config import compose
    from ablate.data.generate import DataConfig, run
    from ablate.data.module import STLDataModule, load_dataset
    from ablate.evaluate import eval_specs, evaluate
    from ablate.factory import build_planner, learned_method

    root = Path(data) if data else run(DataConfig(), progress=False)
    manifest, specs, demos = load_dataset(root)
    cfg = compose(["eval.samples=1024", "eval.ode_steps=10", "eval.precision=fp32"])
    torch.manual_seed(0)
    planner, env = build_planner(cfg, manifest["stats"])
    times = []
    if kind == "train":
        enc = type(planner.encoder)
        dm = STLDataModule(root, batch_size=256, featurize=enc.featurize, collate=enc.collate)
        dm.setup()
        batch = next(iter(dm.train_dataloader()))
        optimizer = torch.optim.Adam(planner.parameters(), lr=1e-4)

        def unit():
            loss = planner.backbone.loss(planner.rows(batch), planner.batch_condition(batch))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        per, work = 4, unit
    else:
        items = eval_specs(specs, demos, "val", 2)
        method = learned_method(cfg, planner, env)
        per, work = len(items), lambda: evaluate(method, env, items, 0, 0, progress=False)
    work()  # warm-up
    go = Path(os.environ["BENCH_GO"])  # start together: say "warm", wait for the parent's signal
    go.with_name(f"{go.name}.warm-{os.getpid()}").touch()
    while not go.exists():
        time.sleep(0.01)
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(1 if kind == "eval" else per):
            work()
        times.append((time.perf_counter() - start) / per)
    return {"seconds": statistics.median(times), "threads": torch.get_num_threads()}


def together(kind: str, threads: int, processes: int, repeats: int, data: str, tmp: Path) -> list[dict]:
    """``processes`` children at once, released together once all are warm."""
    go = tmp / f"bench-threads-go-{os.getpid()}-{kind}-{threads}-{processes}"
    for stale in [go, *tmp.glob(go.name + ".warm-*")]:
        stale.unlink(missing_ok=True)
    env = {**os.environ, "BENCH_GO": str(go), "OMP_NUM_THREADS": str(threads)}
    command = [sys.executable, __file__, "--child", kind, str(threads), str(repeats), "--data", data]
    children = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
                for _ in range(processes)]
    while len(list(tmp.glob(go.name + ".warm-*"))) < processes and all(c.poll() is None for c in children):
        time.sleep(0.1)
    go.touch()
    out = []
    for c in children:
        stdout, stderr = c.communicate()
        if c.returncode != 0:
            sys.stderr.write(stderr[-3000:])
            raise SystemExit(f"bench_threads: a {kind} child failed (exit {c.returncode})")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="", help="dataset folder (default: the default dataset, built if missing)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", default=None)
    parser.add_argument("--child", nargs=3, default=None, metavar=("KIND", "THREADS", "REPEATS"))
    args = parser.parse_args()
    if args.child:
        kind, threads, repeats = args.child
        print(json.dumps(measure(kind, int(threads), int(repeats), args.data)))
        return
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from ablate.threads import available_cores, share
    from machine import cpu_model  # bench/machine.py

    cores = available_cores()
    tmp = Path(os.environ.get("TMPDIR", "/tmp"))
    rows = []
    for kind in ("train", "eval"):
        for label, threads, processes in (("alone, every core", cores, 1), ("alone, 1 thread", 1, 1),
                                          ("two at once, every core each", cores, 2),
                                          ("two at once, split", share(2, cores), 2)):
            results = together(kind, threads, processes, args.repeats, args.data, tmp)
            each = [r["seconds"] for r in results]
            rows.append({"workload": kind, "situation": label, "threads": threads, "processes": processes,
                         "seconds_each": each, "throughput": sum(1 / s for s in each)})
            print(f"{kind:5s}  {label:30s}  threads {threads}  s/unit per process "
                  f"{', '.join(f'{s:.3f}' for s in each)}  machine {rows[-1]['throughput']:.2f}/s", flush=True)
    print(f"cpu: {cpu_model()}, {cores} cores available")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
