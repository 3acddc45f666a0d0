"""Ctrl-C (SIGINT) and SIGTERM during fit, eval, data and a sweep: one line naming the
command that continues the work, exit 130 (143), and that command resumes it.

Each command runs in a subprocess, paused at a known point (a patched hook writes a marker
file, then sleeps) so the signal lands mid-work every time; the printed command then runs
as printed (``ablate`` read as ``python -m ablate``), without the pause."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import torch

from ablate.cli import main
from ablate.interrupt import continuation

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["logger.wandb=disabled", "eval.n_specs=2", "eval.samples=2", "eval.ode_steps=1", "eval.splits=[val]",
         "trainer.batch_size=8", "encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]

# the hooks: each patches one function to write the marker and sleep at a point mid-work
PAUSES = {
    "fit": """
        import ablate.fit as f
        from lightning.pytorch.callbacks import Callback
        class Pause(Callback):
            def on_train_epoch_start(self, trainer, module):
                if trainer.current_epoch == 1:  # epoch 0 is trained and checkpointed
                    pause()
        callbacks = f.checkpoint_callbacks
        f.checkpoint_callbacks = lambda *a, **k: callbacks(*a, **k) + [Pause()]
    """,
    "eval": """
        from ablate.eval_resume import EvalProgress
        save = EvalProgress.save
        def saving(self, rows, *a):
            save(self, rows, *a)
            if len(rows) == 1:  # one specification scored and saved
                pause()
        EvalProgress.save = saving
    """,
    "data": """
        import ablate.data.generate as g
        shard = g.generate_shard
        def generating(config, index):
            if index == 1:  # shard 0 is written
                pause()
            return shard(config, index)
        g.generate_shard = generating
    """,
}

RUNNER = """
import os, sys, time
from pathlib import Path
marker = Path(sys.argv[1])
def pause():
    marker.write_text(str(os.getpid()))
    time.sleep(300)
{hook}
from ablate.cli import main
sys.exit(main(sys.argv[2:]))
"""


def env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "ABLATE_THREADS": "1"}


def start_paused(hook: str, argv: list[str], marker: Path) -> subprocess.Popen:
    """``hook``: a name in :data:`PAUSES`, or the code itself."""
    code = RUNNER.format(hook=textwrap.dedent(PAUSES.get(hook, hook)))
    return subprocess.Popen([sys.executable, "-c", code, str(marker), *argv], cwd=ROOT, env=env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(marker: Path, process: subprocess.Popen, seconds: float = 240) -> None:
    deadline = time.monotonic() + seconds
    while not marker.exists():
        if process.poll() is not None:
            raise AssertionError(f"ended before the pause (rc {process.returncode}): {process.communicate()}")
        if time.monotonic() > deadline:
            process.kill()
            raise AssertionError("never reached the pause")
        time.sleep(0.2)


def interrupt(hook: str, argv: list[str], tmp_path: Path, sig=signal.SIGINT) -> tuple[list[str], str]:
    """Run ``ablate <argv>`` paused at ``hook``, send ``sig``; check the exit status and the
    one line; returns the printed command and the whole stderr."""
    marker = tmp_path / "paused"
    process = start_paused(hook, argv, marker)
    wait_for(marker, process)
    process.send_signal(sig)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 128 + sig, (process.returncode, out, err)
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1, err
    assert f"interrupted ({signal.Signals(sig).name})" in lines[0], lines[0]
    assert "Traceback" not in err and "Detected KeyboardInterrupt" not in err and "Received SIGTERM" not in err, err
    assert err.rstrip().endswith(lines[0]), err  # the last word: nothing after it
    command = shlex.split(lines[0].split("continue with: ", 1)[1])
    assert command[0] == "ablate"
    return command[1:], err


def rerun(command: list[str]) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "ablate", *command], cwd=ROOT, env=env(),
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, (done.stdout, done.stderr)
    return done


def test_the_continuation_resumes_a_fit_and_never_overwrites():
    assert continuation(["fit", "a=1", "run.overwrite=true"], "fit") == ["ablate", "fit", "a=1", "run.resume=true"]
    assert continuation(["fit", "run.resume=false", "b=2"], "fit") == ["ablate", "fit", "b=2", "run.resume=true"]
    assert continuation(["--threads", "2", "eval", "run=R"], "eval") == ["ablate", "--threads", "2", "eval", "run=R"]
    assert continuation(["sweep", "smoke", "--workers", "2"], "sweep") == ["ablate", "sweep", "smoke", "--workers", "2"]


def test_a_keyboard_interrupt_in_process_is_one_line_and_130(monkeypatch, capsys):
    import ablate.cli.runs as runs_cli

    def stop(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(runs_cli, "run", stop)
    assert main(["runs", "somewhere"]) == 130
    err = capsys.readouterr().err
    assert err == "ablate runs: interrupted (SIGINT); finished work is kept, continue with: ablate runs somewhere\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # pytest's handler is back


@pytest.mark.heavy(40)
@pytest.mark.parametrize("sig", [signal.SIGINT, pytest.param(signal.SIGTERM, marks=pytest.mark.slow)])
def test_an_interrupted_fit_names_its_resume_and_it_resumes(tiny_data, tmp_path, sig):
    run = tmp_path / "run"
    argv = ["fit", f"data.path={tiny_data}", f"run.dir={run}", "trainer.max_epochs=2", *QUICK]
    command, _ = interrupt("fit", argv, tmp_path, sig)
    assert command == [*argv, "run.resume=true"]
    assert torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)["epoch"] == 0
    assert not (run / "results.json").exists()
    done = rerun(command)
    assert "Restoring states from the checkpoint path" in done.stdout + done.stderr
    assert torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)["epoch"] == 1
    assert (run / "results.json").exists()


@pytest.mark.slow
def test_an_interrupted_eval_names_its_rerun_and_it_resumes(tiny_data, tmp_path):
    run = tmp_path / "run"
    assert main(["fit", f"data.path={tiny_data}", f"run.dir={run}", "trainer.max_epochs=1", *QUICK]) == 0
    argv = ["eval", f"run={run}", "n_specs=2", "samples=4", "ode_steps=1", "split=val"]
    command, _ = interrupt("eval", argv, tmp_path)
    assert command == argv
    assert [p.name for p in run.glob("results*.json")] == ["results.json"] and list(run.glob("eval*.partial.json"))
    done = rerun(command)
    assert "resuming after 1 specifications" in done.stdout + done.stderr
    assert len(list(run.glob("results*.json"))) == 2 and not list(run.glob("eval*.partial.json"))


@pytest.mark.slow
def test_an_interrupted_dataset_names_its_rerun_and_it_resumes(tmp_path):
    out = tmp_path / "data"
    argv = ["data", "env=linear", "n_specs=4", "shard_size=2", "workers=1", f"out={out}",
            "solver.starts=2", "solver.inits=2", "solver.iterations=20"]
    command, _ = interrupt("data", argv, tmp_path, signal.SIGTERM)
    assert command == argv
    assert [p.name for p in out.glob("shard-*.h5")] == ["shard-00000.h5"]
    done = rerun(command)
    assert "1 shards generated" in done.stdout + done.stderr
    assert len(list(out.glob("shard-*.h5"))) == 2


@pytest.mark.heavy(40)
def test_an_interrupted_sweep_stops_its_cells_and_names_its_rerun(tiny_data, tmp_path):
    """The cell processes are stand-ins that pause (the parent's part is under test); the
    printed command then runs the real cell."""
    sweep = tmp_path / "tiny.yaml"
    fixed = [f"data.path={tiny_data}", "trainer.max_epochs=1", *QUICK]
    sweep.write_text(f"name: tiny\nfixed: {fixed}\ngrid:\n  encoder: [gcn]\n")
    argv = ["sweep", str(sweep), "--root", str(tmp_path / "runs")]
    stand_in = tmp_path / "cell.sh"
    stand_in.write_text(f"#!/bin/sh\necho $$ > {tmp_path / 'paused'}\nexec sleep 300\n")
    stand_in.chmod(0o755)
    hook = f"import ablate.sweep.executors as x\nx.sys = type('S', (), {{'executable': {str(stand_in)!r}}})"
    marker = tmp_path / "paused"
    process = start_paused(hook, argv, marker)
    wait_for(marker, process)
    time.sleep(0.5)
    child = int(marker.read_text())
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    line = err.strip().splitlines()[-1]
    assert line == f"ablate sweep: interrupted (SIGINT); finished work is kept, continue with: {shlex.join(['ablate', *argv])}"
    with pytest.raises(ProcessLookupError):
        os.kill(child, 0)  # the running cell was stopped with the sweep
    done = rerun(argv)
    assert "all 1 cells done" in done.stdout
