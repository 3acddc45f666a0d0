"""Nothing lost, nothing mixed, nothing silent: run folders, resume history, bad values,
non-finite training, and unreadable or hostile checkpoints (the CLI's view: exit 2 and one line)."""

from __future__ import annotations

import csv
import os
import shutil
from pathlib import Path

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from ablate.cli import main
from ablate.config import _all_keys, compose
from ablate.config import compose_eval

SMALL = ["encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]
QUICK = ["trainer.max_epochs=1", "logger.wandb=disabled", "eval.n_specs=1", "eval.samples=2", "eval.ode_steps=1",
         "eval.splits=[val]", "trainer.batch_size=8", *SMALL]


def fit_args(data: Path, folder: Path, *more: str) -> list[str]:
    return ["fit", f"data.path={data}", f"run.dir={folder}", *QUICK, *more]


def one_line_error(capsys, *parts: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for part in parts:
        assert part in err, err
    return err


@pytest.fixture(scope="module")
def finished_run(tiny_data, tmp_path_factory) -> Path:
    """A finished 2-epoch run (read-only: tests that change it work on a copy)."""
    folder = tmp_path_factory.mktemp("runs") / "done"
    assert main(fit_args(tiny_data, folder, "trainer.max_epochs=2", "trainer.log_every_n_steps=1")) == 0
    return folder


def copy_of(run: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(run, tmp_path / "copy"))


def test_a_used_run_folder_is_refused_unless_resumed_or_overwritten(tiny_data, finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    before = {p.name: p.read_bytes() for p in (run / "checkpoints").iterdir()}
    assert main(fit_args(tiny_data, run)) == 2
    one_line_error(capsys, "already holds a run", "run.resume=true", "run.overwrite=true", "new run.dir")
    assert {p.name: p.read_bytes() for p in (run / "checkpoints").iterdir()} == before  # no last-v1.ckpt beside
    stranger = tmp_path / "notes"
    stranger.mkdir()
    (stranger / "todo.txt").write_text("mine")
    assert main(fit_args(tiny_data, stranger, "run.overwrite=true")) == 2
    one_line_error(capsys, "not a run folder")
    assert (stranger / "todo.txt").read_text() == "mine"  # never deleted
    assert main(fit_args(tiny_data, run, "run.overwrite=true", "trainer.log_every_n_steps=1")) == 0
    capsys.readouterr()
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["best.ckpt", "last.ckpt"]
    assert torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)["epoch"] == 0  # the new 1-epoch run
    epochs = {float(r["epoch"]) for r in csv.DictReader(open(run / "logs" / "metrics.csv")) if r.get("epoch")}
    assert epochs == {0.0}  # the old run's rows went with it


def test_a_refused_refit_leaves_the_finished_run_as_it_was(tiny_data, finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    files = {p: p.read_bytes() for p in run.rglob("*") if p.is_file() and "wandb" not in p.parts}
    for bad, message in ((["trainer.precision=fp13"], "trainer.precision=fp13: must be one of auto"),
                         (["trainer.precision=fp13", "run.resume=true"], "trainer.precision=fp13"),
                         (["encoder.hidden=32", "run.resume=true"], "was trained with encoder="),
                         (["run.resume=true", "run.overwrite=true"], "choose one")):
        assert main(fit_args(tiny_data, run, *bad)) == 2
        one_line_error(capsys, message)
        assert {p: p.read_bytes() for p in files} == files
    assert main(["eval", f"run={run}", "n_specs=1", "samples=2", "ode_steps=1", "split=val"]) == 0


def test_resume_keeps_the_history_of_metrics(tiny_data, finished_run, tmp_path):
    run = copy_of(finished_run, tmp_path)
    path = run / "logs" / "metrics.csv"
    old = list(csv.DictReader(open(path)))
    assert {float(r["epoch"]) for r in old if r.get("epoch")} == {0.0, 1.0}
    with open(path, "a", newline="") as f:  # rows of an epoch the kill cut short: trained again
        f.write(",".join("2" if k == "epoch" else ("999" if k == "train/loss" else "")
                         for k in old[0].keys()) + "\n")
    assert main(fit_args(tiny_data, run, "trainer.max_epochs=3", "trainer.log_every_n_steps=1", "run.resume=true")) == 0
    rows = list(csv.DictReader(open(path)))
    assert rows[: len(old)] == old  # the first two epochs' rows, kept as they were
    assert {float(r["epoch"]) for r in rows if r.get("epoch")} == {0.0, 1.0, 2.0}
    assert not any(r.get("train/loss") == "999" for r in rows)


@pytest.mark.parametrize("override, message", [
    ("trainer.max_epochs=0", "trainer.max_epochs=0: must be >= 1"),
    ("trainer.max_epochs=-1", "trainer.max_epochs=-1: must be >= 1"),
    ("trainer.devices=0", "trainer.devices=0: must be >= 1"),
    ("trainer.accelerator=tpu", "trainer.accelerator=tpu: must be one of auto, cpu"),
    ("trainer.max_time=abc", "trainer.max_time=abc: must be DD:HH:MM:SS"),
    ("trainer.precision=fp13", "trainer.precision=fp13: must be one of"),
    ("model.dim=0", "model.dim=0: must be >= 1"),
    ("model.dim=-4", "model.dim=-4: must be >= 1"),
    ("model.dim=3", "model.dim=3: the U-Net (model.net=unet) needs a multiple of 8"),
    ("data.demos_per_spec=-1", "data.demos_per_spec=-1: must be >= 1"),
    ("data.n_specs=0", "data.n_specs=0: must be >= 1"),
    ("eval.n_specs=0", "eval.n_specs=0: must be >= 1"),
    ("eval.samples=0", "eval.samples=0: must be an integer from 1 to 1,048,576"),
    ("optim.lr=-1", "optim.lr=-1: must be a finite number > 0"),
    ("logger.wandb=maybe", "logger.wandb=maybe: must be one of online, offline, disabled"),
])
def test_bad_values_are_refused_at_compose_with_key_value_and_range(override, message):
    with pytest.raises(ValueError) as err:
        compose([override])
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_key_given_twice_is_judged_by_the_value_used():
    with pytest.raises(ValueError, match=r"trainer.max_epochs=0: must be >= 1"):
        compose(["trainer.max_epochs=abc", "trainer.max_epochs=0"])
    with pytest.raises(ValueError, match=r"trainer.max_epochs=abc: expected int"):
        compose(["trainer.max_epochs=0", "trainer.max_epochs=abc"])
    assert compose(["trainer.max_epochs=abc", "trainer.max_epochs=3"]).trainer.max_epochs == 3


@pytest.mark.parametrize("override, message", [
    ("samples=0", "eval.samples=0: must be an integer from 1 to 1,048,576"), ("samples=-3", "eval.samples=-3: must be an integer from 1 to 1,048,576"),
    ("samples=abc", "eval.samples=abc: expected int"), ("samples=2.5", "eval.samples=2.5: expected int"),
    ("ode_steps=1.5", "eval.ode_steps=1.5: expected int"), ("n_specs=0", "eval.n_specs=0: must be >= 1"),
    ("split=test", "eval.splits=['test']: must be a non-empty list"), ("samples", "expected key=value"),
])
def test_eval_overrides_are_typed_and_ranged_like_fit(override, message):
    with pytest.raises(ValueError) as err:
        compose_eval(compose([]), [override])
    assert message in str(err.value)


def test_cli_refuses_a_bad_value_before_making_anything(tiny_data, tmp_path, capsys):
    assert main(fit_args(tiny_data, tmp_path / "r", "trainer.max_epochs=0")) == 2
    one_line_error(capsys, "trainer.max_epochs=0: must be >= 1")
    assert not (tmp_path / "r").exists()


def test_a_non_finite_loss_stops_training_and_writes_no_results(tiny_data, tmp_path, capsys):
    run = tmp_path / "nan"
    assert main(fit_args(tiny_data, run, "optim.lr=1e8", "trainer.max_epochs=20")) == 2
    one_line_error(capsys, "training stopped: the training loss is", "lower optim.lr")
    assert not list(run.glob("results*.json"))
    last = run / "checkpoints" / "last.ckpt"
    if last.exists():  # epochs before the first non-finite loss were finite
        state = torch.load(last, weights_only=True)["state_dict"]
        assert all(torch.isfinite(t).all() for t in state.values() if t.is_floating_point())


def test_eval_refuses_a_model_with_non_finite_weights(finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    state = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    name = next(k for k, t in state["state_dict"].items() if t.is_floating_point())
    state["state_dict"][name].fill_(float("nan"))
    torch.save(state, run / "checkpoints" / "last.ckpt")
    assert main(["eval", f"run={run}", "n_specs=1", "samples=2", "ode_steps=1"]) == 2
    one_line_error(capsys, "weights are not finite", "nothing evaluated")
    assert not list(run.glob("results-*.json"))


class _Payload:
    """Unpickling this runs code: creates the marker file."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.mkdir, (str(self.marker),))


def test_checkpoints_are_loaded_weights_only_whatever_the_environment_says(
        tiny_data, finished_run, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")
    run = copy_of(finished_run, tmp_path)
    marker = tmp_path / "payload-ran"
    state = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    torch.save({**state, "extra": _Payload(marker)}, run / "checkpoints" / "last.ckpt")
    assert main(["eval", f"run={run}", "n_specs=1", "samples=2", "ode_steps=1"]) == 2
    one_line_error(capsys, "last.ckpt: refused by weights-only loading")
    assert main(fit_args(tiny_data, run, "trainer.max_epochs=3", "run.resume=true")) == 2
    one_line_error(capsys, "last.ckpt: refused by weights-only loading")
    assert not marker.exists()


def test_a_truncated_checkpoint_is_one_line_naming_the_file(tiny_data, finished_run, tmp_path, capsys):
    run = copy_of(finished_run, tmp_path)
    last = run / "checkpoints" / "last.ckpt"
    last.write_bytes(last.read_bytes()[:1000])
    assert main(["eval", f"run={run}", "n_specs=1"]) == 2
    one_line_error(capsys, "last.ckpt: not a readable checkpoint")
    assert main(fit_args(tiny_data, run, "trainer.max_epochs=3", "run.resume=true")) == 2
    one_line_error(capsys, "last.ckpt: not a readable checkpoint")


@pytest.mark.parametrize("text, problem", [
    ('{"eval": {}, "metrics": {"val": []}}', "metrics.val is not a mapping"),
    ('{"eval": null, "metrics": {"val": {"satisfaction": "x"}}}', "metrics.val.satisfaction is 'x', not a number"),
    ('{"eval": [1], "metrics": {}}', "'eval' is not a mapping"), ('[]', "not a JSON object"), ('{"eval": {}}', "no 'metrics' mapping"),
])
def test_report_says_what_is_wrong_with_a_results_file(tmp_path, text, problem):
    from reports.gather import gather

    (tmp_path / "good").mkdir()
    (tmp_path / "good" / "results.json").write_text('{"eval": {}, "metrics": {"val": {"satisfaction": 0.5}}}')
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "results.json").write_text(text)
    gathered = gather(tmp_path)
    assert gathered.problems == [f"{tmp_path / 'bad' / 'results.json'}: cannot read ({problem})"]
    assert [r["value"] for r in gathered.rows if r["metric"] == "satisfaction"] == [0.5]


def test_a_method_folder_holds_one_method(tiny_data, finished_run, tmp_path, capsys):
    common = [f"data.path={tiny_data}", "split=val", "n_specs=1"]
    folder = tmp_path / "grad"
    assert main(["eval", "method=grad_lite", f"run.dir={folder}", *common, "iterations=2", "inits=4"]) == 0
    assert main(["eval", "method=grad_lite", f"run.dir={folder}", *common, "iterations=3", "inits=4"]) == 0
    capsys.readouterr()
    assert len(list(folder.glob("results-*.json"))) == 2  # two settings, side by side
    assert main(["eval", "method=cem", f"run.dir={folder}", *common, "iterations=2"]) == 2
    one_line_error(capsys, "holds grad_lite on linear, not cem on linear")
    assert main(["eval", "method=cem", f"run.dir={finished_run}", *common, "iterations=2"]) == 2
    one_line_error(capsys, "holds a trained run")


KEYS = sorted(set(_all_keys(compose([]))) - {"run.dir", "data.path"})
VALUES = st.one_of(st.integers(-10**6, 10**6).map(str), st.floats(allow_nan=True).map(str), st.booleans().map(str),
                   st.text(max_size=12), st.sampled_from(["[]", "[1,2]", "{}", "${x}", "${oc.env:HOME}", "null", "-0",
                                                          "1e400", "nan", "inf", "'a'", '"', "[", "a=b", "\x00"]))


@pytest.mark.heavy(13)
@settings(max_examples=300, deadline=None)
@given(key=st.sampled_from(KEYS), value=VALUES)
def test_no_config_value_gives_anything_but_a_one_line_value_error(key, value):
    try:
        cfg = compose([f"{key}={value}"])
    except ValueError as exc:
        assert str(exc) and "\n" not in str(exc)
    else:
        OmegaConf.to_container(cfg, resolve=True)  # what fit reads: resolvable to the end


@settings(max_examples=150, deadline=None)
@given(key=st.sampled_from(sorted(compose([]).eval) + ["split"]), value=VALUES)
def test_no_eval_value_gives_anything_but_a_one_line_value_error(key, value):
    try:
        cfg = compose_eval(compose([]), [f"{key}={value}"])
    except ValueError as exc:
        assert str(exc) and "\n" not in str(exc)
    else:
        OmegaConf.to_container(cfg, resolve=True)


def test_fit_builds_its_dataset_on_data_device(monkeypatch):
    import ablate.factory as factory

    seen = {}
    monkeypatch.setattr(factory.generate, "run", lambda config, wait=False: seen.update(device=config.device) or "x")
    factory.dataset_root(compose(["data.device=cpu"]))
    assert seen == {"device": "cpu"}
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match=r"data.device=cuda: must be auto or cpu, or cuda where torch sees"):
            compose(["data.device=cuda"])


def test_an_eval_device_override_moves_the_planner(finished_run, tmp_path, monkeypatch):
    import ablate.fit as fit

    run = copy_of(finished_run, tmp_path)
    moved = []
    monkeypatch.setattr(fit, "eval_device", lambda cfg: moved.append(cfg.eval.device) or torch.device("cpu"))
    fit.evaluate_run(run, overrides=["device=cpu", "n_specs=1", "samples=2", "ode_steps=1", "split=val"], tag="-d")
    assert "cpu" in moved and (run / "results-d.json").exists()
