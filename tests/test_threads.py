"""Thread use is deliberate: the cores a process may use (affinity, cgroup quota), an explicit
``--threads`` / ``ABLATE_THREADS``, and a sweep's local workers splitting the cores."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
import torch

from ablate import threads
from ablate.cli import main
from ablate.sweep import executors


@pytest.fixture(autouse=True)
def restore_threads():
    """The CLI sets torch's threads and the environment for good: put both back."""
    before = torch.get_num_threads(), {k: os.environ.get(k) for k in (threads.ENV, "OMP_NUM_THREADS")}
    os.environ.pop(threads.ENV, None)
    yield
    torch.set_num_threads(before[0])
    for key, value in before[1].items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


@pytest.mark.parametrize("v2, v1, expected", [
    ("150000 100000\n", None, 2), ("100000 100000\n", None, 1), ("50000 100000\n", None, 1),
    ("max 100000\n", None, None), (None, ("400000", "100000"), 4), (None, ("-1", "100000"), None),
    (None, None, None), ("garbage\n", ("250000", "100000"), 3)])
def test_the_cgroup_quota_in_cores(tmp_path, v2, v1, expected):
    v2_path = tmp_path / "cpu.max"
    v1_paths = (tmp_path / "quota", tmp_path / "period")
    if v2 is not None:
        v2_path.write_text(v2)
    if v1 is not None:
        for path, text in zip(v1_paths, v1):
            path.write_text(text)
    assert threads.quota_cores(v2_path, v1_paths) == expected


def test_available_cores_is_the_affinity_capped_by_the_quota(monkeypatch):
    affinity = len(os.sched_getaffinity(0))
    monkeypatch.setattr(threads, "quota_cores", lambda: None)
    assert threads.available_cores() == affinity
    monkeypatch.setattr(threads, "quota_cores", lambda: 1)
    assert threads.available_cores() == 1
    monkeypatch.setattr(threads, "quota_cores", lambda: affinity + 7)
    assert threads.available_cores() == affinity


def test_parse_threads_and_the_environment(monkeypatch):
    assert threads.parse_threads("auto", "x") == threads.available_cores()
    assert threads.parse_threads("3", "x") == threads.parse_threads(3, "x") == 3
    for bad in ("0", "-1", "two", "1.5", ""):
        with pytest.raises(ValueError, match="must be auto or a whole number >= 1"):
            threads.parse_threads(bad, "--threads")
    monkeypatch.setenv(threads.ENV, "1")
    assert threads.configured() == 1
    assert threads.share(2) == 1
    assert threads.share(2, cores=8) == 4 and threads.share(3, cores=2) == 1


def test_the_cli_applies_threads(monkeypatch, capsys):
    formula = "F[0,20] circle(1, 2, 0.5)"
    assert main(["--threads", "1", "stl", "show", formula]) == 0
    assert torch.get_num_threads() == 1 and os.environ[threads.ENV] == "1"
    monkeypatch.setenv(threads.ENV, "2")
    assert main(["stl", "show", formula]) == 0
    assert torch.get_num_threads() == 2
    assert main(["--threads", "0", "stl", "show", formula]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--threads='0': must be auto or a whole number >= 1" in err, err


def test_local_sweep_workers_split_the_cores(monkeypatch, tmp_path):
    seen = []

    class FakePopen:  # a cell process that has already finished
        def __init__(self, args, env, **kwargs):
            seen.append((env[threads.ENV], env["OMP_NUM_THREADS"]))

        def wait(self) -> int:
            return 0

    monkeypatch.setattr(executors.subprocess, "Popen", FakePopen)
    monkeypatch.setattr(executors, "_gpu_count", lambda: 0)
    monkeypatch.setenv(threads.ENV, "4")
    folders = [tmp_path / f"c{i}" for i in range(3)]
    for folder in folders:
        folder.mkdir()
    executors.run_local(folders, workers=2, progress=False)
    assert seen == [("2", "2")] * 3
    seen.clear()
    executors.run_local(folders[:1], workers=4, progress=False)  # one cell: it gets every core
    assert seen == [("4", "4")]
