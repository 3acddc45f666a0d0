"""Which specifications an evaluation scores, and from where (``eval.specs``)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from omegaconf import OmegaConf

import envs
from ablate.cli import main
from ablate.data.generate import VAL_EVERY, own_starts
from ablate.data.shards import load_dataset
from ablate.evaluate import StartsMismatch, eval_items, eval_specs, recorded_settings
from ablate.stl.templates import TEMPLATES


def settings(specs: str, n: int = 100, splits=("train",)):
    return OmegaConf.create({"n_specs": n, "splits": list(splits), "specs": specs})


def test_solved_takes_the_specs_with_a_demonstration_from_their_first_one(tiny_data) -> None:
    manifest, specs, demos = load_dataset(tiny_data)
    items = eval_items(settings("solved"), manifest, specs, demos)
    solved = [i for i, n in zip(specs["spec_index"].tolist(), specs["n_demos"].tolist())
              if n > 0 and i % VAL_EVERY != VAL_EVERY - 1]
    assert [it.index for it in items] == solved and len(solved) < 8  # tiny_data leaves train specs unsolved
    for it in items:
        first = np.flatnonzero(demos["spec_index"] == it.index)[0]
        np.testing.assert_array_equal(it.x0, demos["x0"][first])
    default = eval_specs(specs, demos, "train", 100)  # the function's default is unchanged
    assert [(a.index, a.x0.tolist()) for a in items] == [(b.index, b.x0.tolist()) for b in default]


def test_all_takes_every_spec_of_the_split_from_its_own_start(tiny_data) -> None:
    manifest, specs, demos = load_dataset(tiny_data)
    items = eval_items(settings("all"), manifest, specs, demos)
    train = [i for i in range(10) if i % VAL_EVERY != VAL_EVERY - 1]
    assert [it.index for it in items] == train
    env = envs.make("linear")
    for it in items:  # the task the generator sampled for it: its formula and its own start
        task = env.sample_task(TEMPLATES[it.index % 4], np.random.default_rng([manifest["settings"]["seed"], it.index]))
        assert str(task.formula) == it.formula and TEMPLATES[it.template] == task.template
        np.testing.assert_allclose(it.x0, task.x0, atol=1e-6)
        own = np.flatnonzero((demos["spec_index"] == it.index) & (demos["start"] == 0))
        if own.size:  # where the solver succeeded from the own start, that demo began here
            np.testing.assert_allclose(it.x0, demos["x0"][own[0]], atol=1e-6)
    assert eval_items(settings("all", n=3), manifest, specs, demos)[-1].index == train[2]
    both = eval_items(settings("all", splits=("train", "val")), manifest, specs, demos)
    assert [it.split for it in both] == ["train"] * 8 + ["val"] * 2


def test_starts_from_other_sampling_code_are_refused(tiny_data) -> None:
    manifest, specs, demos = load_dataset(tiny_data)
    moved = dict(demos, x0=demos["x0"] + np.float32(0.5))
    with pytest.raises(StartsMismatch, match=r"specification \d+: its rebuilt initial state .* eval.specs=solved"):
        eval_items(settings("all"), manifest, specs, moved)
    other = dict(manifest, settings=dict(manifest["settings"], seed=manifest["settings"]["seed"] + 1))
    with pytest.raises(StartsMismatch):
        eval_items(settings("all"), other, specs, demos)
    assert set(own_starts(manifest["settings"], [0, 7])) == {0, 7}
    # the evaluated specs' own demonstrations moved away: the probes still catch other code
    val = np.isin(demos["spec_index"], [4, 9])
    elsewhere = dict(demos, start=np.where(val, 1, demos["start"]).astype(demos["start"].dtype),
                     x0=np.where(val[:, None], demos["x0"], demos["x0"] + np.float32(0.5)))
    with pytest.raises(StartsMismatch):
        eval_items(settings("all", splits=("val",)), manifest, specs, elsewhere)
    assert len(eval_items(settings("all", splits=("val",)), manifest, specs, dict(demos, start=np.where(
        val, 1, demos["start"]).astype(demos["start"].dtype)))) == 2  # the same, unmoved: accepted
    with pytest.raises(StartsMismatch, match="no demonstration of the dataset began at its task's own start"):
        eval_items(settings("all"), manifest, specs, dict(demos, start=demos["start"] + 1))


def test_the_default_is_not_recorded_and_all_is() -> None:
    assert recorded_settings({"samples": 4, "specs": "solved"}) == {"samples": 4}
    assert recorded_settings({"samples": 4, "specs": "all"}) == {"samples": 4, "specs": "all"}


def test_ablate_eval_scores_all_specs_and_says_so(tiny_data, tmp_path, capsys) -> None:
    folder = tmp_path / "grad"
    common = ["eval", "method=grad_lite", f"run.dir={folder}", f"data.path={tiny_data}", "split=train", "iterations=2"]
    assert main(common) == 0
    assert main([*common, "specs=all"]) == 0
    solved = json.loads((folder / "results-splittrain-iterations2.json").read_text())
    every = json.loads((folder / "results-splittrain-iterations2-specsall.json").read_text())
    assert "specs" not in solved["eval"] and every["eval"]["specs"] == "all"
    assert solved["metrics"]["train"]["n_specs"] == 6 and every["metrics"]["train"]["n_specs"] == 8
    assert main([*common, "specs=some"]) == 2
    err = capsys.readouterr().err
    assert "specs" in err and "some" in err and "Traceback" not in err
