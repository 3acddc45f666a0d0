"""Start-up cost: seconds to import what each kind of command needs, in a fresh process.

    python bench/bench_startup.py [--repeats 3]

Every sweep cell, ``ablate data`` run, DDP worker and test subprocess pays this before it does
any work. Rows: the libraries alone (torch; torch + Lightning, which brings torchmetrics;
torch + PyG), then the project's entry points: ``ablate.cli`` (``ablate --help``), the data
generator, a classical sweep cell (no model), and a trained cell's ``ablate.fit``. Medians of
``--repeats`` fresh processes, the CPU named.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ROWS = {
    "torch": "import torch",
    "torch + lightning": "import torch, lightning",
    "torch + torch_geometric": "import torch, torch_geometric",
    "ablate.cli (ablate --help)": "import ablate.cli",
    "ablate.data.generate (ablate data)": "import ablate.cli, ablate.data.generate",
    "classical sweep cell": "import ablate.sweep.cell, ablate.method_eval, ablate.factory",
    "trained sweep cell (ablate.fit)": "import ablate.sweep.cell, ablate.fit",
}
TIMER = "import time; t = time.perf_counter(); {code}; print(time.perf_counter() - t)"


def seconds(code: str) -> float:
    out = subprocess.run([sys.executable, "-c", TIMER.format(code=code)], cwd=ROOT, capture_output=True,
                         text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"CPU: {cpu_model()}; median of {args.repeats} fresh processes")
    print(f"{'imports':40s} seconds")
    for name, code in ROWS.items():
        print(f"{name:40s} {statistics.median(seconds(code) for _ in range(args.repeats)):.2f}")


if __name__ == "__main__":
    main()
