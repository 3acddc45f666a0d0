"""The house rules (README, "Layout") are import-linter contracts in pyproject.toml: they
hold, they cover every module of ablate/, and breaking one makes ``lint-imports`` fail."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: import-linter brings tomli
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[1]
PARTS = ("ablate", "encoders", "backbones", "envs", "reports", "sweeps")


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` on the tree at ``root`` (its pyproject.toml and packages)."""
    command = [sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command as c; "
               "sys.exit(c.main(standalone_mode=False))"]
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, timeout=120, check=False)


def contracts() -> list[dict]:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]


def test_the_house_rules_hold():
    out = lint_imports(REPO)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    assert "Contracts: 5 kept, 0 broken." in out.stdout


def test_every_module_of_ablate_sits_in_a_layer():
    layers = next(c for c in contracts() if c["type"] == "layers")["layers"]
    named = {name.strip().strip("()") for layer in layers for name in layer.replace("|", ":").split(":")}
    modules = {f"ablate.{p.stem if p.is_file() else p.name}" for p in (REPO / "ablate").iterdir()
               if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").exists()}
    assert modules <= named, f"not in any layer of contract 5: {sorted(modules - named)}"
    assert set(PARTS) - {"ablate"} <= named | {"sweeps"}  # sweeps holds only YAML grid files


def test_breaking_a_rule_fails_lint_imports(tmp_path):
    for part in PARTS:
        shutil.copytree(REPO / part, tmp_path / part, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path)
    linear = tmp_path / "envs" / "linear.py"
    linear.write_text(linear.read_text() + "\nimport encoders  # breaks rule 2\n")
    out = lint_imports(tmp_path)
    assert out.returncode != 0
    assert "2. envs import neither encoders nor backbones BROKEN" in out.stdout
    assert "envs.linear -> encoders" in out.stdout
