"""The lm encoder's frozen forward: a batch of template formulas through all-MiniLM-L6-v2.

    python bench/bench_lm.py [--batch 256] [--repeats 5] [--text plain|spelled|both]
        [--device auto|cpu|cuda] [--compare gcn ...] [--json FILE]

Times, as the median of ``--repeats`` runs after one warm-up, per text: the featurisation of
the batch (tokenising both texts, done once per formula and cached by the data module in
training), the collate, and the frozen forward (``torch.no_grad``, eval mode, fp32) of the
collated batch, with the frozen LM's memo off (``memo_limit = 0``): what a step pays for the
condition of texts it has not seen; then the same batch again with every text memoised. The
formulas are the four templates in turn (``ablate.stl.templates``, default scene, seed 0).
``--compare`` times other encoders' forward on the same formulas, in the same run. Prints the
CPU model (``/proc/cpuinfo``) and torch's thread count (or the GPU's name). Needs the lm extra
(``pip install -e ".[lm]"``). Not a test: figures depend on the machine and on its other jobs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import torch

import encoders
from ablate.stl.templates import TEMPLATES, SceneConfig, sample_template
from machine import cpu_model  # bench/machine.py (python bench/bench_lm.py puts bench/ on the path)


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def median_seconds(fn, repeats: int, device: torch.device) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        sync(device)
        start = time.perf_counter()
        fn()
        sync(device)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--text", choices=["plain", "spelled", "both"], default="both")
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    parser.add_argument("--compare", nargs="*", default=[], help="other encoders to time on the same batch")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    device = torch.device("cuda" if args.device == "auto" and torch.cuda.is_available() else
                          ("cpu" if args.device == "auto" else args.device))

    rng = np.random.default_rng(0)
    scene = SceneConfig()
    formulas = [sample_template(TEMPLATES[i % len(TEMPLATES)], scene, rng).formula for i in range(args.batch)]
    where = (f"{cpu_model()}, torch {torch.__version__}, {torch.get_num_threads()} threads"
             if device.type == "cpu" else torch.cuda.get_device_name(device))
    print(f"{where}; batch {args.batch}; medians of {args.repeats} repeats (after a warm-up)")

    rows = []
    cls = encoders.ENCODERS["lm"]
    start = time.perf_counter()
    items = [cls.featurize(f) for f in formulas]  # first call: loads the tokenizer (once per process)
    print(f"lm: first featurisation of the batch (tokenizer load included) {time.perf_counter() - start:.2f} s")
    featurize = median_seconds(lambda: [cls.featurize(f) for f in formulas], args.repeats, torch.device("cpu"))
    collate = median_seconds(lambda: cls.collate(items), args.repeats, torch.device("cpu"))
    batch = encoders.to_device(cls.collate(items), device)
    for text in (["plain", "spelled"] if args.text == "both" else [args.text]):
        enc = encoders.make("lm", text=text).to(device).eval()
        enc.memo_limit = 0  # time the LM itself, not the frozen LM's memo
        ids, _ = batch[text]
        with torch.no_grad():
            forward = median_seconds(lambda: enc(batch), args.repeats, device)
        rows.append({"encoder": f"lm (text={text})", "tokens": int(ids.shape[1]),
                     "featurize_s": featurize, "collate_s": collate, "forward_s": forward})
        enc.memo_limit = 1 << 16
        with torch.no_grad():
            enc(batch)  # every text read once
            memo = median_seconds(lambda: enc(batch), args.repeats, device)
        rows.append({"encoder": "  memoised", "tokens": None, "featurize_s": None, "collate_s": None,
                     "forward_s": memo})
    for name in args.compare:
        enc = encoders.make(name).to(device).eval()
        one = encoders.to_device(enc.collate([enc.featurize(f) for f in formulas]), device)
        with torch.no_grad():
            forward = median_seconds(lambda: enc(one), args.repeats, device)
        rows.append({"encoder": name, "tokens": None, "featurize_s": None, "collate_s": None, "forward_s": forward})

    print(f"{'encoder':<20} {'L (padded)':>10} {'featurize':>10} {'collate':>9} {'forward':>9} {'per formula':>12}")
    for r in rows:
        feat = f"{r['featurize_s']:.3f} s" if r["featurize_s"] is not None else "-"
        coll = f"{r['collate_s'] * 1e3:.1f} ms" if r["collate_s"] is not None else "-"
        print(f"{r['encoder']:<20} {r['tokens'] or '-':>10} {feat:>10} {coll:>9} {r['forward_s']:>7.3f} s "
              f"{r['forward_s'] / args.batch * 1e3:>9.2f} ms")
    if args.json:
        args.json.write_text(json.dumps({"where": where, "batch": args.batch, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
