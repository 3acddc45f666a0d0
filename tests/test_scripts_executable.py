"""Every shell script under ``bench/`` and ``tools/`` is committed executable (git mode
100755), so that ``bench/gpu_check.sh`` runs as ``docs/gpu.md`` says."""

from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def committed_modes() -> dict[str, str]:
    """git's mode of each ``*.sh`` under bench/ and tools/ (the index: what a clone gets)."""
    out = subprocess.run(["git", "-C", str(REPO), "ls-files", "-s", "--", "bench/*.sh", "tools/*.sh"],
                         capture_output=True, text=True, timeout=30, check=True).stdout
    return {line.split("\t", 1)[1]: line.split()[0] for line in out.splitlines()}


def test_every_shell_script_is_committed_executable():
    modes = committed_modes()
    on_disk = sorted(str(p.relative_to(REPO)) for d in ("bench", "tools") for p in (REPO / d).glob("*.sh"))
    assert "bench/gpu_check.sh" in modes, "bench/gpu_check.sh is not tracked by git"
    assert sorted(modes) == on_disk, f"untracked scripts: {sorted(set(on_disk) - set(modes))}"
    not_executable = [path for path, mode in modes.items() if mode != "100755"]
    assert not not_executable, f"committed without the run bit (git update-index --chmod=+x): {not_executable}"
