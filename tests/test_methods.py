"""Planning methods: the registry, Grad / Grad-lite / CEM, refinement, CTG guidance, and
every method through ``ablate eval`` with the same result fields."""

from __future__ import annotations

import csv
import dataclasses
import json

import pytest
import torch
from planners import SMALL, tiny_planner

import envs
from ablate.cli import main
from ablate.methods import METHODS, make
from ablate.methods.cem import CEMConfig
from ablate.methods.grad import GradConfig
from ablate.methods.learned import Learned, LearnedConfig, refine
from ablate.stl import parse, robustness

ENV = envs.make("linear")
X0 = torch.tensor([-3.0, -3.0])
EASY = parse("F[0,63] circle(2, 2, 0.8)")
HARD = parse("F[0,30] circle(2, -2, 0.6) & F[31,63] circle(-2, 2, 0.6) & G[0,63] !circle(0, 0, 1)")
FAST = {"grad": GradConfig(inits=16, iterations=30), "grad_lite": GradConfig(inits=16, iterations=10),
        "cem": CEMConfig(population=32, elites=6, iterations=20)}


def learned_settings(**changes) -> LearnedConfig:
    """The default eval settings (the composed config's) with ``changes``."""
    return dataclasses.replace(Learned.base_defaults(), **changes)


def test_learned_settings_have_no_defaults_but_the_configs():
    from ablate.config import compose

    assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(LearnedConfig))
    section = compose(["eval.ode_steps=7", "eval.samples=9"]).eval
    assert LearnedConfig.from_eval(section) == dataclasses.replace(Learned.base_defaults(), ode_steps=7, samples=9)
    assert Learned.base_defaults().ode_steps == compose([]).eval.ode_steps


def best(formula, controls) -> float:
    states = ENV.rollout(X0[None].expand(len(controls), -1), controls)
    return robustness(formula, ENV.positions(states)).max().item()


def test_registry_names_every_method() -> None:
    assert {"grad", "grad_lite", "cem", "learned"} <= set(METHODS)
    with pytest.raises(ValueError, match="unknown method 'gard'; choose one of"):
        make("gard", ENV)
    assert make("grad_lite", ENV).config.iterations == 10 and make("grad", ENV).config.iterations == 50
    panda = envs.make("panda")  # per-env defaults: the paper's longer Panda runs
    assert [make(n, panda).config.iterations for n in ("grad_lite", "grad", "cem")] == [50, 150, 200]
    assert make("cem", ENV).config.iterations == 100 and make("cem", panda).config.population == 64


@pytest.mark.parametrize("name", sorted(FAST))
def test_classical_plans_have_shapes_limits_and_are_seeded(name) -> None:
    method = make(name, ENV, config=FAST[name])
    a = method.plan(HARD, X0, torch.Generator().manual_seed(3))
    b = method.plan(HARD, X0, torch.Generator().manual_seed(3))
    K = a.controls.shape[0]
    assert a.controls.shape == (K, ENV.horizon, 2) and a.predicted.shape == (K, ENV.horizon + 1, 2)
    assert torch.equal(a.controls, b.controls)
    assert a.controls.abs().max() <= 1.0
    torch.testing.assert_close(a.predicted, ENV.rollout(X0[None].expand(K, -1), a.controls))


def test_grad_never_worse_than_its_start_and_solves_an_easy_task() -> None:
    config = FAST["grad"]
    for formula in (EASY, HARD):
        plans = make("grad", ENV, config=config).plan(formula, X0, torch.Generator().manual_seed(0))
        z0 = config.init_scale * torch.randn((1, config.inits, ENV.horizon, 2), generator=torch.Generator().manual_seed(0))
        start = best(formula, ENV.squash(z0[0]))
        assert best(formula, plans.controls) >= start
        if formula is EASY:
            assert start < 0 < best(EASY, plans.controls)  # from far away to inside the goal


def test_cem_improves_on_its_first_population() -> None:
    first = make("cem", ENV, config=CEMConfig(population=32, elites=6, iterations=1))
    many = make("cem", ENV, config=FAST["cem"])
    for formula in (EASY, HARD):
        start = best(formula, first.plan(formula, X0, torch.Generator().manual_seed(1)).controls)
        end = best(formula, many.plan(formula, X0, torch.Generator().manual_seed(1)).controls)
        assert end >= start  # same seed: the first population is shared, and its best is carried
        if formula is EASY:
            assert end > start and end > 0


def test_cem_rejects_more_elites_than_population() -> None:
    with pytest.raises(ValueError, match="elites <= population"):
        make("cem", ENV, config=CEMConfig(population=4, elites=8))


def test_refinement_never_lowers_the_best_and_raises_it_on_random_plans() -> None:
    controls = 0.3 * torch.randn((32, ENV.horizon, 2), generator=torch.Generator().manual_seed(0))
    config = learned_settings(refine_steps=40, refine_keep=8, refine_lr=0.05)
    refined, states, steps = refine(ENV, HARD, X0, controls, config)
    assert refined.shape == (8, ENV.horizon, 2) and states.shape == (8, ENV.horizon + 1, 2)
    assert steps == 40  # no stop: every step runs
    assert refined.abs().max() <= 1.0
    assert best(HARD, refined) > best(HARD, controls)  # 40 steps from random plans must help


def test_refinement_stops_early_once_a_plan_reaches_stop_rho() -> None:
    controls = 0.3 * torch.randn((32, ENV.horizon, 2), generator=torch.Generator().manual_seed(0))
    full = learned_settings(refine_steps=40, refine_keep=8)
    early = learned_settings(refine_steps=40, refine_keep=8, refine_stop_rho=0.05, refine_check_every=2)
    refined_full = refine(ENV, EASY, X0, controls, full)[0]
    refined, _, steps = refine(ENV, EASY, X0, controls, early)
    assert best(EASY, controls) < 0.05 <= best(EASY, refined)  # it refined, and reached the level
    assert not torch.equal(refined, refined_full)  # ... and stopped before the 40 steps
    assert 2 <= steps < 40 and steps % 2 == 0  # at a check, every 2 steps
    check_every_step = learned_settings(refine_steps=40, refine_keep=8, refine_stop_rho=0.05, refine_check_every=1)
    first = refine(ENV, EASY, X0, controls, check_every_step)[2]
    assert steps - 2 < first <= steps  # the first step at which a plan reached the level
    torch.testing.assert_close(refine(ENV, EASY, X0, controls, learned_settings(refine_steps=first, refine_keep=8))[0],
                               refine(ENV, EASY, X0, controls, check_every_step)[0])  # = that many plain steps
    done = learned_settings(refine_steps=40, refine_keep=8, refine_stop_rho=best(EASY, refined) - 1e-4)
    nothing, _, none = refine(ENV, EASY, X0, refined, done)
    assert nothing.shape[0] == 0 and none == 0  # already there: nothing refined, no steps


def test_grad_early_stop_matches_the_full_run_until_it_stops() -> None:
    full = make("grad", ENV, config=GradConfig(inits=16, iterations=30))
    early = make("grad", ENV, config=GradConfig(inits=16, iterations=30, stop_rho=0.05, check_every=2))
    a = full.plan(EASY, X0, torch.Generator().manual_seed(0))
    b = early.plan(EASY, X0, torch.Generator().manual_seed(0))
    assert best(EASY, b.controls) >= 0.05 and not torch.equal(a.controls, b.controls)
    assert a.solver_iterations == 30 and 2 <= b.solver_iterations < 30
    torch.testing.assert_close(b.controls[16:], a.controls[16:])  # the same initial plans
    with pytest.raises(ValueError, match="check_every"):
        make("grad", ENV, config=GradConfig(stop_rho=0.0, check_every=0)).plan(EASY, X0, torch.Generator())


def test_learned_refinement_adds_refined_plans_and_zero_steps_changes_nothing(tiny_data) -> None:
    planner, env = tiny_planner(tiny_data, "flow")
    plain = Learned(env, planner, learned_settings(samples=16, ode_steps=2))
    refined = Learned(env, planner, learned_settings(samples=16, ode_steps=2, refine_steps=5, refine_keep=4))
    a = plain.plan(HARD, X0, torch.Generator().manual_seed(0))
    b = refined.plan(HARD, X0, torch.Generator().manual_seed(0))
    assert b.controls.shape[0] == 20 and torch.equal(b.controls[:16], a.controls)
    assert best(HARD, b.controls) >= best(HARD, a.controls)
    assert a.solver_iterations is None and b.solver_iterations == 5


def test_ctg_guidance_at_scale_zero_reproduces_unguided_samples(tiny_data) -> None:
    planner, env = tiny_planner(tiny_data, "ctg", "encoder=goal", "backbone.guide_scale=0.0")
    cond = planner.encoder.to_device(planner.encoder.collate([planner.encoder.featurize(HARD)]))
    unguided = planner.sample(cond, X0, 8, 20, generator=torch.Generator().manual_seed(0))
    off = planner.sample(cond, X0, 8, 20, generator=torch.Generator().manual_seed(0), formula=HARD, env=env)
    assert torch.equal(unguided[0], off[0]) and torch.equal(unguided[1], off[1])
    planner.backbone.guide_scale = 1.0
    on = planner.sample(cond, X0, 8, 20, generator=torch.Generator().manual_seed(0), formula=HARD, env=env)
    assert not torch.equal(on[0], unguided[0])

    def cost(controls):  # the guidance cost, on the final rollouts
        rho = robustness(HARD, env.positions(env.rollout(X0[None].expand(8, -1), controls)), tau=20.0)
        return torch.relu(0.5 - rho).mean().item()

    assert cost(on[0]) < cost(unguided[0])  # guidance lowers what it descends


def test_the_planner_guides_by_the_declared_capability(tiny_data) -> None:
    """A backbone not declared ``guided`` is sampled unguided even given a formula and an env,
    whatever attributes it has; the planner takes only a :class:`backbones.Backbone`."""
    from ablate.planner import Planner

    planner, env = tiny_planner(tiny_data, "flow")
    planner.backbone.guide = lambda *args: pytest.fail("an unguided backbone's guide was asked for")
    cond = planner.encoder.to_device(planner.encoder.collate([planner.encoder.featurize(HARD)]))
    plain = planner.sample(cond, X0, 4, 5, generator=torch.Generator().manual_seed(0))
    given = planner.sample(cond, X0, 4, 5, generator=torch.Generator().manual_seed(0), formula=HARD, env=env)
    assert torch.equal(plain[0], given[0]) and torch.equal(plain[1], given[1])
    with pytest.raises(TypeError, match="must be a backbones.Backbone, got Linear"):
        Planner(planner.encoder, torch.nn.Linear(2, 2), planner.normalizer, 2, 2)


def test_every_method_goes_through_ablate_eval_with_the_same_fields(tiny_data, tmp_path, capsys) -> None:
    common = [f"data.path={tiny_data}", "split=val", "n_specs=2"]
    folders = {}
    for name, settings in (("grad_lite", ["iterations=2", "inits=4"]), ("grad", ["iterations=3", "inits=4"]),
                           ("cem", ["iterations=2", "population=8", "elites=2"])):
        folders[name] = tmp_path / name
        assert main(["eval", f"method={name}", f"run.dir={folders[name]}", *common, *settings]) == 0
    for backbone, encoder in (("flow", "gcn"), ("ddpm", "gcn"), ("ctg", "goal"), ("ltldog", "goal")):
        folders[backbone] = tmp_path / backbone
        fit = ["fit", f"data.path={tiny_data}", f"run.dir={folders[backbone]}", f"backbone={backbone}",
               f"encoder={encoder}", "trainer.max_epochs=1", "logger.wandb=disabled", "eval.n_specs=1",
               "eval.samples=4", "eval.ode_steps=2", "trainer.batch_size=8", *SMALL]
        assert main(fit) == 0
        assert main(["eval", f"run={folders[backbone]}", *common[1:], "samples=4", "ode_steps=2"]) == 0
    assert main(["eval", f"run={folders['flow']}", *common[1:], "samples=4", "ode_steps=2", "refine_steps=2",
                 "refine_keep=2"]) == 0
    capsys.readouterr()
    fields, headers = set(), set()
    for name, folder in folders.items():
        result = json.loads(next(folder.glob("results-splitval-n_specs2*.json")).read_text())
        fields.add(tuple(sorted(result["metrics"]["val"])))
        with open(next(folder.glob("eval-splitval-n_specs2*.csv"))) as f:
            headers.add(tuple(next(csv.reader(f))))
        assert result["metrics"]["val"]["n_specs"] == 2, name
    assert len(fields) == 1 and len(headers) == 1
    steps = {name: json.loads(next(folder.glob("results-splitval-n_specs2*.json")).read_text())
             ["metrics"]["val"]["solver_iterations_median"] for name, folder in folders.items()}
    assert steps == {"grad_lite": 2, "grad": 3, "cem": None, "flow": None, "ddpm": None, "ctg": None, "ltldog": None}
    refined = next((tmp_path / "flow").glob("eval-*refine_steps2*.csv"))
    with open(refined) as f:
        assert {r["solver_iterations"] for r in csv.DictReader(f)} == {"2"}
    assert (tmp_path / "flow" / "results-splitval-n_specs2-samples4-ode_steps2-refine_steps2-refine_keep2.json").exists()


def test_eval_errors_name_the_problem(tiny_data, capsys) -> None:
    assert main(["eval", "method=cem", f"data.path={tiny_data}", "iters=3"]) == 2
    assert "unknown key 'iters'; did you mean 'elites'?" in capsys.readouterr().err
    assert main(["eval", "method=gard", f"data.path={tiny_data}"]) == 2
    assert "unknown method 'gard'; choose one of ['cem', 'grad', 'grad_lite']" in capsys.readouterr().err
    assert main(["eval", "split=val"]) == 2
    assert "exactly one of run=<run folder> or method=<name>" in capsys.readouterr().err


def test_compare_runs_every_entry_once_and_resumes(tiny_data, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path / "home"))
    fit = [f"data.path={tiny_data}", "trainer.max_epochs=1", "logger.wandb=disabled", "eval.n_specs=1",
           "eval.samples=4", "eval.ode_steps=2", "trainer.batch_size=8", *SMALL]
    spec = {"name": "tiny", "fit": fit, "eval": ["split=val", "n_specs=2", "samples=4"], "baseline": "cem",
            "methods": {"grad_lite": {"method": "grad_lite", "settings": ["iterations=2", "inits=4"]},
                        "cem": {"method": "cem", "settings": ["iterations=2", "population=8", "elites=2"]},
                        "cem, 4 elites": {"method": "cem", "settings": ["iterations=2", "population=8", "elites=4"]},
                        "flow": {"fit": [], "eval": ["ode_steps=2"]},
                        "flow + refinement": {"fit": [], "eval": ["ode_steps=2", "refine_steps=2"]}}}
    path = tmp_path / "tiny.yaml"
    path.write_text(json.dumps(spec))  # JSON is YAML
    assert main(["compare", str(path)]) == 0
    out = capsys.readouterr().out
    table = tmp_path / "home" / "compare" / "tiny" / "compare.md"
    assert f"table: {table}" in out
    with open(table.with_suffix(".csv")) as f:
        rows = list(csv.DictReader(f))
    assert [r["entry"] for r in rows] == list(spec["methods"]) and {r["split"] for r in rows} == {"val"}
    assert all(r["n_specs"] == "2" and 0 <= float(r["satisfaction"]) <= 1 for r in rows)
    assert [r["solver_iterations_median"] for r in rows] == ["2.0", "", "", "", "2.0"]  # grad_lite, cem x 2, flow, refined
    lines = table.read_text().splitlines()
    assert "| x cem's median |" in lines[0] and lines[2].endswith("| 2 |") and lines[3].endswith("| 1.00 | - |")
    cem = float(rows[1]["seconds_median"])
    for r in rows:  # every runtime as a multiple of the baseline entry's
        assert float(r["seconds_median_ratio"]) == pytest.approx(float(r["seconds_median"]) / cem)
    runs = list((tmp_path / "home" / "runs").iterdir())
    assert len(runs) == 1  # both flow entries share one trained run
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "home").rglob("results*.json")}
    assert len(stamps) == 6  # fit's own results.json + five entries
    folders = {p.parent.name for p in stamps if "compare" in p.parts}
    assert folders == {"grad_lite", "cem", "cem-4-elites"}  # a folder per classical entry
    assert main(["compare", str(path)]) == 0  # finished: nothing is recomputed
    assert stamps == {p: p.stat().st_mtime_ns for p in (tmp_path / "home").rglob("results*.json")}


def test_every_shipped_comparison_file_composes() -> None:
    """Every entry of every file in sweeps/compare: its fit and eval overrides and its
    classical settings are valid, so a long comparison does not stop at its tenth entry."""
    from pathlib import Path

    from ablate.compare import load
    from ablate.config import apply_overrides, compose
    from ablate.config import compose_eval

    files = sorted((Path(__file__).parents[1] / "sweeps" / "compare").glob("*.yaml"))
    assert files
    for path in files:
        spec = load(path)
        for name, body in spec["methods"].items():
            cfg = compose([*spec["fit"], *body["fit"]])
            compose_eval(cfg, [*spec["eval"], *body["eval"]])
            if "method" in body:
                apply_overrides(METHODS[body["method"]].defaults(envs.make(cfg.env.name)), body["settings"])
    linear = load(files[0])
    assert linear["baseline"] == "grad" and "flow-mlp (1 step, 64 samples) + refinement, stop" in linear["methods"]


@pytest.mark.parametrize("text,message", [
    ("methods: {}", "needs a 'methods' mapping"),
    ("methods: {a: {method: grad, fit: []}}", "methods.a: give exactly one of"),
    ("methods: {a: {method: grad, setings: []}}", "methods.a: unknown key(s) ['setings']"),
    ("methods: {a: {method: grad}}\nevals: []", "unknown key 'evals'"),
    ("methods: {a: {method: grad, eval: split=val}}", "methods.a.eval must be a list"),
    ("methods: {a: {method: grad}}\nbaseline: grad", "baseline 'grad' is not an entry; entries: ['a']"),
])
def test_compare_file_errors_name_file_and_key(tmp_path, capsys, text, message) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["compare", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and message in err


def test_compare_refuses_multi_device_fits(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path / "home"))
    path = tmp_path / "ddp.yaml"
    path.write_text("methods: {flow: {fit: [trainer.devices=2]}}")
    assert main(["compare", str(path)]) == 2
    err = capsys.readouterr().err
    assert "methods.flow: ablate compare trains in its own process, on one device" in err
    assert not (tmp_path / "home" / "runs").exists()  # refused before any training
