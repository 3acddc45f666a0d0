"""Nothing lost under faults (#40): overwrite deletes only a marked run's own files, and only
once everything is built; a resume checks the checkpoint before touching a file; checkpoints
are staged beside their target (atomic on any filesystem, even killed mid-save); one writer
per run folder."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import pytest
import torch

from ablate import checkpoint_io, folder_lock, run_folder
from ablate.cli import main
from test_run_safety import copy_of, finished_run, fit_args, one_line_error  # noqa: F401 (finished_run: a fixture)


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes), the lock file aside."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != run_folder.LOCK}


def test_overwrite_refuses_a_folder_that_only_looks_like_a_run(tiny_data, tmp_path, capsys):
    folder = tmp_path / "thesis"
    (folder / "logs").mkdir(parents=True)
    (folder / "thesis.tex").write_text("three years")
    assert main(fit_args(tiny_data, folder, "run.overwrite=true")) == 2
    one_line_error(capsys, "not a run folder", "thesis.tex")
    assert (folder / "thesis.tex").read_text() == "three years" and (folder / "logs").is_dir()


def test_overwrite_refuses_an_unmarked_run(tiny_data, finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    (run / run_folder.MARKER).unlink()  # a run from before the marker, or a look-alike
    before = snapshot(run)
    assert main(fit_args(tiny_data, run, "run.overwrite=true")) == 2
    one_line_error(capsys, run_folder.MARKER, "delete it yourself")
    assert snapshot(run) == before


def test_overwrite_deletes_only_what_the_run_wrote(tiny_data, finished_run, tmp_path):
    run = copy_of(finished_run, tmp_path)
    (run / "notes.txt").write_text("why this run")
    old = (run / "checkpoints" / "last.ckpt").read_bytes()
    assert main(fit_args(tiny_data, run, "run.overwrite=true", "seed=3")) == 0
    assert (run / "notes.txt").read_text() == "why this run"
    assert (run / "checkpoints" / "last.ckpt").read_bytes() != old
    assert not list(run.glob("results-*.json"))  # the old run's tagged results went with it


def test_overwrite_deletes_nothing_when_the_new_run_cannot_be_built(finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    before = snapshot(run)
    assert main(fit_args(tmp_path / "nonexistent", run, "run.overwrite=true")) == 2
    assert "nonexistent" in capsys.readouterr().err
    assert snapshot(run) == before


def test_resume_refuses_another_models_checkpoint_before_touching_a_file(tiny_data, finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    last = run / "checkpoints" / "last.ckpt"
    state = torch.load(last, weights_only=True)
    name = next(k for k, v in state["state_dict"].items() if v.ndim == 1)
    state["state_dict"][name] = torch.zeros(state["state_dict"][name].shape[0] + 3)
    torch.save(state, last)
    before = snapshot(run)
    assert main(fit_args(tiny_data, run, "run.resume=true", "trainer.max_epochs=3")) == 2
    one_line_error(capsys, "does not fit the model", f"size mismatch for {name}", "nothing was changed")
    assert snapshot(run) == before


def test_a_second_writer_is_refused_while_the_first_holds_the_run(tiny_data, finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    before = snapshot(run)
    with folder_lock.hold(run / run_folder.LOCK, "test"):
        assert run_folder.holder(run)["pid"] == os.getpid()
        assert main(fit_args(tiny_data, run, "run.resume=true", "trainer.max_epochs=3")) == 2
        one_line_error(capsys, "in use by another process", f"pid {os.getpid()}")
        assert main(["eval", f"run={run}", "n_specs=1", "samples=2", "split=val"]) == 2
        one_line_error(capsys, "in use by another process")
    assert snapshot(run) == before
    assert run_folder.holder(run) is None


def test_an_evaluation_records_the_checkpoint_it_scored(finished_run):
    from ablate.data.shards import read_json

    weights = read_json(finished_run / "results.json")["weights"]
    state = torch.load(finished_run / "checkpoints" / "last.ckpt", weights_only=True)
    assert weights["checkpoint"] == "last" and weights["epoch"] == state["epoch"] == 1
    assert len(weights["sha256"]) == 64


def test_checkpoints_are_never_staged_in_the_temporary_directory(tiny_data, tmp_path, monkeypatch):
    """Lightning's own writer stages in tempfile's folder and moves across filesystems (a
    copy into last.ckpt); ablate fit's must not stage there at all."""
    def no_staging(*args, **kwargs):
        raise AssertionError("a checkpoint was staged by tempfile.mkstemp")

    monkeypatch.setattr(tempfile, "mkstemp", no_staging)
    folder = tmp_path / "run"
    assert main(fit_args(tiny_data, folder)) == 0
    assert run_folder.load_checkpoint(folder / "checkpoints" / "last.ckpt")["epoch"] == 0


def test_save_atomic_works_where_renames_across_folders_fail(tmp_path, monkeypatch):
    real = os.replace

    def same_folder_only(src, dst, *args, **kwargs):
        if Path(src).parent != Path(dst).parent:
            raise OSError(errno.EXDEV, "Invalid cross-device link")
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", same_folder_only)
    monkeypatch.setattr(os, "rename", same_folder_only)
    target = tmp_path / "checkpoints" / "last.ckpt"
    checkpoint_io.save_atomic({"state_dict": {"w": torch.ones(3)}}, target)
    assert torch.equal(torch.load(target, weights_only=True)["state_dict"]["w"], torch.ones(3))
    assert sorted(p.name for p in target.parent.iterdir()) == ["last.ckpt"]


def test_a_failed_save_keeps_the_old_checkpoint_and_no_staging_file(tmp_path, monkeypatch):
    target = tmp_path / "last.ckpt"
    checkpoint_io.save_atomic({"epoch": 1}, target)

    def disk_full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", disk_full)
    with pytest.raises(OSError, match="No space"):
        checkpoint_io.save_atomic({"epoch": 2}, target)
    assert torch.load(target, weights_only=True) == {"epoch": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.ckpt"]


KILLED_SAVE = textwrap.dedent("""
    import os, sys, time, torch
    from ablate import checkpoint_io
    target = sys.argv[1]
    checkpoint_io.save_atomic({"epoch": 1, "w": torch.zeros(4)}, target)
    def slow(fd):  # the new bytes are written, not yet renamed: the moment a kill hurts most
        print("saving", flush=True)
        time.sleep(60)
    os.fsync = slow
    checkpoint_io.save_atomic({"epoch": 2, "w": torch.ones(4_000_000)}, target)
""")


@pytest.mark.heavy(5)
def test_kill_9_during_a_save_leaves_the_old_checkpoint(tmp_path):
    target = tmp_path / "checkpoints" / "last.ckpt"
    proc = subprocess.Popen([sys.executable, "-c", KILLED_SAVE, str(target)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "saving"
        assert checkpoint_io.partial_path(target).stat().st_size > 16_000_000
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert torch.load(target, weights_only=True)["epoch"] == 1
    assert checkpoint_io.remove_partials(target.parent) == [checkpoint_io.partial_path(target)]
    assert sorted(p.name for p in target.parent.iterdir()) == ["last.ckpt"]


def test_results_are_checked_before_they_are_trusted(finished_run, tmp_path):
    from ablate.results_check import ResultsError, check_results

    run = copy_of(finished_run, tmp_path)
    path = run / "results.json"
    assert check_results(path)["metrics"]["val"]["n_specs"] == 1
    good = path.read_text()
    data = json.loads(good)
    for edit, message in ((7.5, "not a rate"), (float("nan"), "not a rate"), (1 - data["metrics"]["val"]["satisfaction"], "gives")):
        data["metrics"]["val"]["satisfaction"] = edit
        path.write_text(json.dumps(data))
        with pytest.raises(ResultsError, match=message):
            check_results(path)
    path.write_text(good[: len(good) // 2])
    with pytest.raises(ResultsError, match=r"results\.json: not readable JSON"):
        check_results(path)
    path.write_text(good)
    csv_path = run / "eval.csv"
    csv_path.write_text(csv_path.read_text().splitlines()[0] + "\n")  # the header alone: rows lost
    with pytest.raises(ResultsError, match=r"n_specs=1, but eval\.csv has 0 rows of val"):
        check_results(path)


@pytest.mark.heavy(20)
def test_a_sweep_redoes_untrusted_results_and_skips_a_cell_another_process_runs(tiny_data, tmp_path, capsys):
    from ablate.sweep.run import run_sweep
    from ablate.sweep.spec import load

    spec = {"name": "t", "fixed": ["env=linear", f"data.path={tiny_data}", "data.workers=1"],
            "grid": {"method": {"cem": ["method=cem", "iterations=2"]}},
            "eval": {"fixed": ["split=val", "n_specs=1", "samples=4"]}}
    path = tmp_path / "s.yaml"
    path.write_text(json.dumps(spec))
    root = tmp_path / "runs"
    assert run_sweep(path, root, progress=False)[1] == 0
    folder = root / "t" / load(path).cells[0].id
    results = next(folder.glob("results*.json"))
    results.write_text(results.read_text()[:20])  # killed mid-write by hand
    summary, failed = run_sweep(path, root, progress=False)
    assert failed == 0 and "skipped (done)" not in summary and "redoing:" in capsys.readouterr().err
    assert json.loads(results.read_text())["metrics"]["val"]["n_specs"] == 1
    results.write_text("{")
    with folder_lock.hold(folder / run_folder.LOCK, "test"):
        summary, failed = run_sweep(path, root, progress=False)
    assert "skipped (running elsewhere)" in summary and "still running in another process" in summary
    assert results.read_text() == "{"  # not touched while another process holds the cell


def test_an_evaluation_whose_plans_are_nan_writes_nothing(finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    last = run / "checkpoints" / "last.ckpt"
    state = torch.load(last, weights_only=True)
    for name, value in state["state_dict"].items():  # finite weights, overflowing activations
        if value.is_floating_point() and value.ndim == 2:
            state["state_dict"][name] = torch.full_like(value, 3e38)
    torch.save(state, last)
    assert main(["eval", f"run={run}", "n_specs=1", "samples=2", "split=val"]) == 2
    one_line_error(capsys, "NaN robustness", "start state", "nothing written")
    assert not list(run.glob("results-*.json"))


def test_seeds_and_samples_are_bounded_with_the_key_named(capsys):
    assert main(["data", "seed=100000000000000000000000"]) == 2
    one_line_error(capsys, "seed=100000000000000000000000", "4,294,967,295")
    assert main(["fit", "eval.samples=1000000000"]) == 2
    one_line_error(capsys, "eval.samples=1000000000", "1,048,576")


@pytest.mark.parametrize("executor, message", [({"name": "submitit", "parameters": {"bogus": 1}}, "bogus"),
                                               ({"name": "slurmish"}, "unknown executor 'slurmish'")])
def test_executor_settings_are_checked_before_anything_is_made(tmp_path, capsys, executor, message):
    path = tmp_path / "s.yaml"
    path.write_text(json.dumps({"name": "t", "grid": {"method": {"cem": ["method=cem"]}}, "executor": executor}))
    assert main(["sweep", str(path), "--root", str(tmp_path / "runs")]) == 2
    one_line_error(capsys, "s.yaml", message)
    assert not (tmp_path / "runs").exists()


def test_ablate_eval_goes_on_with_the_fits_own_evaluation_when_it_was_cut_short(finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    (run / "results.json").unlink()
    (run / "eval.csv").unlink()
    (run / "eval.partial.json").write_text("{}")  # what a kill during the fit's closing evaluation leaves
    assert main(["eval", f"run={run}"]) == 0
    assert "continuing the fit's own evaluation" in capsys.readouterr().out
    assert (run / "results.json").exists() and not list(run.glob("results-*.json"))
    assert not (run / "eval.partial.json").exists()


@pytest.mark.parametrize("damage, message", [("rate", "not a rate in [0, 1]"), ("rows", "rows of val")])
def test_a_report_leaves_out_results_it_cannot_trust_and_says_why(finished_run, tmp_path, damage, message):
    from reports.gather import gather

    root = tmp_path / "runs"
    run = Path(shutil.copytree(finished_run, root / "a"))
    ours = lambda g: [r for r in g.rows if r["results_file"] == "results.json"]  # noqa: E731
    assert ours(gather(root)) and not gather(root).problems
    if damage == "rate":
        data = json.loads((run / "results.json").read_text())
        data["metrics"]["val"]["satisfaction"] = 7.5
        (run / "results.json").write_text(json.dumps(data))
    else:
        (run / "eval.csv").write_text((run / "eval.csv").read_text().splitlines()[0] + "\n")
    gathered = gather(root)
    assert len(gathered.problems) == 1 and message in gathered.problems[0] and str(run) in gathered.problems[0]
    assert not ours(gathered)


def test_pool_workers_end_with_a_killed_parent(tmp_path) -> None:
    """``ablate data``'s pool workers get SIGTERM when their parent is killed -9 (Linux); a busy
    one would otherwise finish its task first (a shard: minutes) with nobody to collect it."""
    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    script = tmp_path / "parent.py"
    script.write_text(
        "import multiprocessing, os, sys, time\n"
        "from ablate.parent_death import die_with_parent\n"
        "if __name__ == '__main__':\n"
        "    ctx = multiprocessing.get_context('spawn')\n"
        "    pool = ctx.Pool(1, initializer=die_with_parent)\n"
        "    print(pool.apply(os.getpid), flush=True)\n"
        "    pool.apply_async(time.sleep, (60,))  # the worker is busy, as with a shard\n"
        "    time.sleep(60)\n")
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    worker = int(parent.stdout.readline())
    os.kill(worker, 0)  # alive
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{worker}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (FileNotFoundError, ProcessLookupError):
            return
        if state == "Z":  # ended, not yet reaped by its new parent
            return
        time.sleep(0.1)
    os.kill(worker, signal.SIGKILL)
    pytest.fail(f"pool worker {worker} outlived its killed parent by 10 s")
