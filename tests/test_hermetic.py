"""The test suite runs under an ABLATE_HOME of its own: a run of it leaves the user's untouched."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROBE = "ABLATE_HOME_PROBE"  # where the probe tests write what they saw (set by the test below only)


@pytest.mark.parametrize("worker", [0, 1])
def test_probe_writes_into_the_home_it_sees(worker) -> None:
    """Run only by the test below, in a pytest of its own: writes into ABLATE_HOME, as the
    commands do, and records where that was."""
    record = os.environ.get(PROBE)
    if not record:
        pytest.skip("a probe for test_a_run_of_the_suite_leaves_the_users_ablate_home_untouched")
    from ablate.naming import ablate_home

    (ablate_home() / "runs").mkdir(parents=True, exist_ok=True)
    (ablate_home() / "runs" / f"probe{worker}").write_text("written by a test")
    Path(f"{record}.{worker}").write_text(json.dumps({"home": str(ablate_home()),
                                                      "xdist": os.environ.get("PYTEST_XDIST_WORKER")}))


@pytest.mark.heavy(20)
def test_a_run_of_the_suite_leaves_the_users_ablate_home_untouched(tmp_path) -> None:
    user = tmp_path / "user-home"
    user.mkdir()
    (user / "mine.txt").write_text("the user's")
    record = tmp_path / "seen"
    env = {**os.environ, "ABLATE_HOME": str(user), PROBE: str(record), "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:randomly", "-n", "2", "-p", "no:cacheprovider",
                           f"{Path(__file__).name}::test_probe_writes_into_the_home_it_sees"],
                          cwd=ROOT / "tests", env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    seen = [json.loads(Path(f"{record}.{w}").read_text()) for w in (0, 1)]
    assert {s["xdist"] for s in seen} <= {"gw0", "gw1"} and None not in {s["xdist"] for s in seen}  # xdist workers ...
    assert seen[0]["home"] == seen[1]["home"] != str(user)  # ... one home, not the user's
    assert sorted(p.name for p in user.rglob("*")) == ["mine.txt"]  # untouched
    assert not Path(seen[0]["home"]).exists()  # removed when the run ended
