"""An interrupted evaluation resumes from its partial file and gives the rows of an
uninterrupted one; a partial file from other settings is set aside, never mixed in."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import envs
from ablate.evaluate import EvalSpec, evaluate, progress_for
from ablate.methods.base import Plans

FORMULAS = ["F[0,20] circle(0.5, 0.5, 0.4)", "G[0,30] !circle(0, 0, 0.3) & F[10,40] circle(-0.5, 0.2, 0.3)",
            "(F[0,20] circle(0.5, 0.5, 0.4)) & (F[20,60] circle(-0.5, -0.5, 0.4))", "F[5,50] circle(0, 0.6, 0.3)"]


class Stop(Exception):
    pass


class RandomControls:
    """Draws K random control sequences from the evaluation's generator; raises Stop on call
    number ``stop_at`` (an interruption mid-evaluation)."""

    name = "random"
    device = torch.device("cpu")

    def __init__(self, env, stop_at: int | None = None) -> None:
        self.env, self.stop_at, self.calls = env, stop_at, 0

    def plan(self, formula, x0, generator, also_keep=None) -> Plans:
        self.calls += 1
        if self.calls == self.stop_at:
            raise Stop
        controls = torch.randn(6, self.env.horizon, self.env.control_dim, generator=generator)
        return Plans(controls, self.env.rollout(x0[None].expand(6, -1), controls))


def items() -> list[EvalSpec]:
    return [EvalSpec(i, f, 0, "val", np.zeros(2, dtype=np.float32)) for i, f in enumerate(FORMULAS)]


def without_seconds(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("seconds", "seconds_total")} for r in rows]


def test_a_killed_evaluation_resumes_with_the_rows_of_an_uninterrupted_one(tmp_path) -> None:
    env = envs.make("linear")
    whole = evaluate(RandomControls(env), env, items(), ood=2, seed=3, progress=False)
    progress = progress_for(tmp_path, "-x", {"samples": 6}, RandomControls(env), items())
    progress.every = 0.0
    with pytest.raises(Stop):
        evaluate(RandomControls(env, stop_at=3), env, items(), ood=2, seed=3, progress=False, resume=progress)
    saved = json.loads((tmp_path / "eval-x.partial.json").read_text())
    assert [r["spec"] for r in saved["rows"]] == [0, 1]
    again = RandomControls(env)
    resumed = evaluate(again, env, items(), ood=2, seed=3, progress=False, resume=progress)
    assert again.calls == 2  # only the two specifications left were planned
    assert without_seconds(resumed) == without_seconds(whole)
    assert resumed[0]["seconds"] == saved["rows"][0]["seconds"]
    progress.clear()
    assert not (tmp_path / "eval-x.partial.json").exists()


def _interrupted(tmp_path, env, settings: dict, stop_at: int):
    """An evaluation under ``settings`` stopped after ``stop_at`` specifications: its partial
    file written (a save after every specification)."""
    progress = progress_for(tmp_path, "", settings, RandomControls(env), items())
    progress.every = 0.0
    with pytest.raises(Stop):
        evaluate(RandomControls(env, stop_at=stop_at), env, items(), seed=3, progress=False, resume=progress)
    return progress


def test_a_partial_file_from_other_settings_is_set_aside_not_mixed_in(tmp_path) -> None:
    env = envs.make("linear")
    whole = evaluate(RandomControls(env), env, items(), seed=3, progress=False)
    _interrupted(tmp_path, env, {"samples": 7}, stop_at=2)
    these = progress_for(tmp_path, "", {"samples": 6}, RandomControls(env), items())
    fresh = RandomControls(env)
    rows = evaluate(fresh, env, items(), seed=3, progress=False, resume=these)
    assert fresh.calls == 4 and without_seconds(rows) == without_seconds(whole)
    assert (tmp_path / "eval.partial.json.stale").exists()


def test_a_corrupt_partial_file_is_set_aside(tmp_path) -> None:
    env = envs.make("linear")
    (tmp_path / "eval.partial.json").write_text("{not json")
    progress = progress_for(tmp_path, "", {}, RandomControls(env), items())
    rows = evaluate(RandomControls(env), env, items(), seed=3, progress=False, resume=progress)
    assert len(rows) == 4 and (tmp_path / "eval.partial.json.stale").read_text() == "{not json"


def test_ablate_eval_leaves_no_partial_file(tiny_data, tmp_path) -> None:
    from ablate.cli import main

    folder = tmp_path / "cem"
    assert main(["eval", "method=cem", f"data.path={tiny_data}", f"run.dir={folder}", "split=val", "n_specs=2",
                 "iterations=1", "population=4", "elites=2"]) == 0
    assert list(folder.glob("results*.json")) and not list(folder.glob("*.partial.json"))


def test_the_key_holds_the_weights_so_a_model_trained_further_starts_over(tmp_path) -> None:
    env, model = envs.make("linear"), torch.nn.Linear(2, 2)
    before = progress_for(tmp_path, "", {}, RandomControls(env), items(), model)
    assert before.key == progress_for(tmp_path, "", {}, RandomControls(env), items(), model).key
    with torch.no_grad():
        model.bias.add_(1e-3)
    after = progress_for(tmp_path, "", {}, RandomControls(env), items(), model)
    assert after.key["weights"] != before.key["weights"]
    before.every = 0.0
    with pytest.raises(Stop):
        evaluate(RandomControls(env, stop_at=3), env, items(), seed=3, progress=False, resume=before)
    fresh = RandomControls(env)
    evaluate(fresh, env, items(), seed=3, progress=False, resume=after)
    assert fresh.calls == 4  # nothing reused


@pytest.mark.parametrize("edit", ["too many rows", "a row without its columns", "another specification's row"])
def test_a_partial_file_whose_rows_do_not_match_the_specifications_is_set_aside(tmp_path, edit) -> None:
    env = envs.make("linear")
    whole = evaluate(RandomControls(env), env, items(), seed=3, progress=False)
    progress = _interrupted(tmp_path, env, {"samples": 6}, stop_at=3)
    path = tmp_path / "eval.partial.json"
    saved = json.loads(path.read_text())
    if edit == "too many rows":
        saved["rows"] = saved["rows"] * 3  # 6 rows for 4 specifications
    elif edit == "a row without its columns":
        del saved["rows"][1]["satisfied"]
    else:
        saved["rows"][1]["spec"] = 3
    path.write_text(json.dumps(saved))
    fresh = RandomControls(env)
    rows = evaluate(fresh, env, items(), seed=3, progress=False, resume=progress)
    assert fresh.calls == 4 and without_seconds(rows) == without_seconds(whole)
    assert (tmp_path / "eval.partial.json.stale").exists()
