"""``data.template_ratios`` and ``data.sequential_windows``: the reference's template shares and
its loose sequential windows, in datasets of their own."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from omegaconf import OmegaConf

import envs
from ablate.config import ConfigError, compose
from ablate.data.generate import (
    DataConfig,
    content_settings,
    data_config,
    dataset_dir,
    generate_shard,
    own_starts,
    run,
    sample_tasks,
    template_of,
    template_shares,
)
from ablate.factory import template_settings
from ablate.solver import SolverConfig
from ablate.stl import And, Atom, Eventually
from ablate.stl.templates import TEMPLATES, SceneConfig, reference_window, sample_template

PAPER = [1, 3, 2, 4]


def test_a_2000_specification_draw_has_the_reference_s_template_shares() -> None:
    shares = template_shares(PAPER)
    drawn = [template_of(0, i, shares) for i in range(2000)]
    for template, want in zip(TEMPLATES, (0.10, 0.30, 0.20, 0.40)):
        assert abs(drawn.count(template) / 2000 - want) <= 0.03, template
    val = [t for i, t in enumerate(drawn) if i % 5 == 4]  # the split is by index: every template in val
    assert {t: val.count(t) / len(val) > want - 0.05 for t, want in zip(TEMPLATES, (0.10, 0.30, 0.20, 0.40))} == \
        dict.fromkeys(TEMPLATES, True)


def test_equal_ratios_keep_the_old_assignment_and_settings() -> None:
    assert template_shares([1, 1, 1, 1]) is None and template_shares([2.5] * 4) is None
    assert [template_of(0, i, None) for i in range(8)] == [TEMPLATES[i % 4] for i in range(8)]
    old = content_settings(DataConfig())
    assert "template_ratios" not in old and "sequential_windows" not in old  # old datasets still match
    assert content_settings(DataConfig(template_ratios=[3, 3, 3, 3])) == old
    paper = content_settings(DataConfig(template_ratios=PAPER, sequential_windows="reference"))
    assert (paper["template_ratios"], paper["sequential_windows"]) == ([1.0, 3.0, 2.0, 4.0], "reference")


def test_tasks_follow_the_drawn_templates_and_the_rest_of_each_stream_is_unchanged() -> None:
    env = envs.make("linear")
    ids = list(range(12))
    tasks, _ = sample_tasks(env, 0, ids, PAPER)
    shares = template_shares(PAPER)
    assert [t.template for t in tasks] == [template_of(0, i, shares) for i in ids]
    uniform, _ = sample_tasks(env, 0, ids)
    for i, (a, b) in enumerate(zip(tasks, uniform)):  # the same template: the same task
        if a.template == b.template:
            assert str(a.formula) == str(b.formula) and np.array_equal(a.x0, b.x0), i


@pytest.mark.parametrize("horizon, m", [(64, 8), (128, 16), (32, 4)])
def test_reference_windows_are_drawn_in_range(horizon, m) -> None:
    rng = np.random.default_rng(0)
    drawn = np.array([reference_window(horizon, rng) for _ in range(4000)])
    assert set(drawn[:, 0]) == set(range(m)) and set(drawn[:, 1]) == set(range(horizon - m, horizon))


def test_reference_sequential_specifications_nest_loose_windows_and_stays() -> None:
    scene = replace(SceneConfig(), sequential_windows="reference")
    rng = np.random.default_rng(1)
    stays = goals = 0
    for _ in range(60):
        s = sample_template("sequential", scene, rng)
        node = next(c for c in (s.formula.args if isinstance(s.formula, And) else (s.formula,))
                    if isinstance(c, Eventually))
        depth = 0
        while isinstance(node, Eventually):
            assert 0 <= node.a <= 7 and 56 <= node.b <= 63  # ta ~ U{0..7}, tb ~ U{H-8..H-1}, H = 64
            inner = node.child
            first = inner.args[0] if isinstance(inner, And) else inner
            stays += not isinstance(first, Atom)  # F[a,b](G[0,td] O & ...): a stay
            node = inner.args[1] if isinstance(inner, And) else None
            depth += 1
        assert depth == len(s.goals)
        goals += depth
    assert 0.3 < stays / goals < 0.7  # a stay on about half the goals
    budgeted = [sample_template("sequential", SceneConfig(), np.random.default_rng(1)) for _ in range(5)]
    assert all(sum(n.b for n in s.formula.walk() if isinstance(n, Eventually)) <= 63 for s in budgeted)


def test_other_template_settings_get_other_folders(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path))
    names = {dataset_dir(DataConfig(**kw)).name for kw in (
        {}, {"template_ratios": PAPER}, {"sequential_windows": "reference"},
        {"template_ratios": PAPER, "sequential_windows": "reference"}, {"template_ratios": [1, 3, 2, 5]})}
    assert len(names) == 5
    assert dataset_dir(DataConfig()).name == "linear-n2000-d2-s0"  # the old name where nothing changed
    assert dataset_dir(DataConfig(template_ratios=PAPER, sequential_windows="reference")).name == \
        "linear-n2000-d2-s0-t1.3.2.4-wreference"


def test_a_run_s_template_keys_reach_its_dataset_and_old_runs_get_the_old_ones() -> None:
    cfg = compose(["protocol=paper"])
    assert template_settings(cfg) == {"template_ratios": PAPER, "sequential_windows": "reference"}
    old = OmegaConf.create(OmegaConf.to_container(compose([])))
    del old.data["template_ratios"], old.data["sequential_windows"]  # a config.yaml made before the keys
    assert template_settings(old) == {"template_ratios": [1.0] * 4, "sequential_windows": "budgeted"}
    assert data_config(["template_ratios=[1,3,2,4]"]).template_ratios == PAPER


@pytest.mark.parametrize("overrides, message", [
    (["template_ratios=[1,2,3]"], r"template_ratios=\[1.0, 2.0, 3.0\]: must be 4 numbers"),
    (["template_ratios=[0,0,0,0]"], "not all 0"),
    (["template_ratios=[1,-1,1,1]"], ">= 0"),
    (["sequential_windows=loose"], "sequential_windows='loose': must be one of budgeted, reference"),
    (["env=pointmaze", "sequential_windows=reference"], "env pointmaze draws no windows"),
])
def test_bad_template_settings_are_one_line_errors(tmp_path, overrides, message) -> None:
    with pytest.raises(ConfigError, match=message):
        run(data_config([*overrides, f"out={tmp_path / 'x'}"]), progress=False)


def test_a_dataset_of_the_paper_s_settings_records_them_and_rebuilds_its_starts(tmp_path) -> None:
    config = DataConfig(n_specs=6, shard_size=6, workers=1, out=str(tmp_path / "d"), template_ratios=PAPER,
                        sequential_windows="reference", solver=SolverConfig(starts=1, inits=1, iterations=2))
    shard = generate_shard(config, 0)
    shares = template_shares(PAPER)
    assert [TEMPLATES[t] for t in shard.specs["template"]] == [template_of(0, i, shares) for i in range(6)]
    assert json.loads(shard.attrs["settings"])["template_ratios"] == [1.0, 3.0, 2.0, 4.0]
    starts = own_starts(content_settings(config), list(range(6)))
    env = replace(envs.make("linear"), scene=replace(envs.make("linear").scene, sequential_windows="reference"))
    tasks, _ = sample_tasks(env, 0, list(range(6)), PAPER)
    assert all(np.allclose(starts[i], t.x0) for i, t in enumerate(tasks))
    assert [str(t.formula) for t in tasks] == list(shard.specs["formula"])


def test_the_paper_protocol_sets_the_reference_s_data_and_evaluation(capsys) -> None:
    from ablate.cli import main

    for env in ("linear", "dubins", "panda"):
        cfg = compose(["protocol=paper", f"env={env}"])
        assert (cfg.eval.shuffle_operands, list(cfg.data.template_ratios), cfg.data.sequential_windows) == \
            (True, PAPER, "reference")
    maze = compose(["protocol=paper", "env=pointmaze"])  # the mazes draw no windows
    assert (maze.eval.shuffle_operands, maze.data.sequential_windows) == (True, "budgeted")
    strict = compose([])
    assert (strict.eval.shuffle_operands, list(strict.data.template_ratios), strict.data.sequential_windows) == \
        (False, [1, 1, 1, 1], "budgeted")
    assert main(["config", "protocol=paper"]) == 0
    out = capsys.readouterr().out
    header = out.split("\nkey ")[0]  # the paragraph above the table names every key the protocol sets
    assert "protocol=paper sets" in header and "eval.shuffle_operands" in header
    assert any(line.startswith("eval.shuffle_operands *") for line in out.splitlines())
    assert not any(line.startswith("eval.ood *") for line in out.splitlines())
    assert main(["config"]) == 0 and "(marked *)" not in capsys.readouterr().out  # strict sets nothing
