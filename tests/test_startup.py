"""Commands that need no model start without the learned side's libraries: ``ablate data``,
``ablate --help`` and a sweep's classical cells import neither Lightning (with torchmetrics,
about 9 s here) nor PyG nor torch's compiler, which every such process would otherwise pay."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("lightning", "torchmetrics", "torch_geometric", "torch._dynamo", "transformers")

CODE = """
import sys
import ablate.cli, ablate.sweep.cell, ablate.data.generate, ablate.method_eval, ablate.factory, ablate.methods
import backbones, envs
print(sorted(m for m in {heavy!r} if m in sys.modules))
"""


def test_the_classical_side_and_the_data_generator_import_no_learned_libraries():
    out = subprocess.run([sys.executable, "-c", CODE.format(heavy=HEAVY)], cwd=REPO, capture_output=True,
                         text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr[-2000:]
