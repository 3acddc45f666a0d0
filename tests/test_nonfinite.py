"""Non-finite robustness never wins a selection (issue #20, items 8 and 9): a NaN sample among
finite ones is ranked lowest by ``finite_or_lowest`` at every argmax / topk / sort (CEM's
elites, refinement's keep, the solver's best start, maze selection in evaluate, ``ablate
plan``), and non-finite inputs (x0, counts) are refused up front with a one-line error."""

from __future__ import annotations

import dataclasses

import sys
import types

import numpy as np
import pytest
import torch

import envs
from ablate.cli import main
from ablate.evaluate import EvalSpec, evaluate
from ablate.methods.base import Plans
from ablate.methods.cem import CEM, CEMConfig
from ablate.methods.learned import Learned, LearnedConfig, refine
from ablate.plan import PlanConfig, plan
from ablate.solver import SolverConfig, best_per_start
from ablate.stl import finite_or_lowest, parse, robustness

ENV = envs.make("linear")
X0 = torch.tensor([-3.0, -3.0])
EASY = parse("F[0,63] circle(2, 2, 0.8)")
NAN, INF = float("nan"), float("inf")


def learned_settings(**changes) -> LearnedConfig:
    """The default eval settings (the composed config's) with ``changes``."""
    return dataclasses.replace(Learned.base_defaults(), **changes)


def test_finite_or_lowest_ranks_nan_and_inf_below_every_real_score():
    rho = torch.tensor([NAN, -5.0, 2.0, INF, -INF, 1.0, NAN])
    key = finite_or_lowest(rho)
    assert key.dtype == rho.dtype and key.shape == rho.shape
    assert torch.equal(key[[1, 2, 5]], rho[[1, 2, 5]]) and (key[[0, 3, 4, 6]] == -INF).all()
    assert int(key.argmax()) == 2
    assert key.topk(3).indices.tolist() == [2, 5, 1]
    assert key.argsort(descending=True)[:3].tolist() == [2, 5, 1]
    assert rho.argmax() != 2 and rho.topk(1).indices.item() != 2  # what torch does unaided
    batch = torch.tensor([[0.5, NAN, 0.1], [NAN, NAN, -1.0]], dtype=torch.float64)
    assert finite_or_lowest(batch).argmax(-1).tolist() == [0, 2]


def _poisoned(real, rows, seen=None):
    """``real`` robustness with the given rows set to NaN; records the best clean score."""
    def robustness_with_nan(formula, pos, tau=None):
        out = real(formula, pos, tau=tau).clone()
        if seen is not None:
            clean = torch.ones(len(out), dtype=torch.bool)
            clean[rows] = False
            seen.append(out[clean].max().item())
        out[rows] = NAN
        return out
    return robustness_with_nan


def _best(formula, controls) -> float:
    states = ENV.rollout(X0[None].expand(len(controls), -1), controls)
    return robustness(formula, ENV.positions(states)).max().item()


def test_cem_never_keeps_a_nan_scored_plan(monkeypatch):
    seen: list[float] = []
    monkeypatch.setattr("ablate.methods.cem.robustness", _poisoned(robustness, [1], seen))
    plans = CEM(ENV, CEMConfig(population=16, elites=4, iterations=6)).plan(EASY, X0, torch.Generator().manual_seed(0))
    # the carried best (row 0) is the best clean plan seen, not the NaN one of iteration 1
    assert _best(EASY, plans.controls[:1]) == pytest.approx(max(seen), abs=1e-5)


def test_cem_returns_plans_when_no_rollout_ever_scores():
    # a window past the horizon: every rollout scores -inf (this crashed: best_u stayed None)
    never = parse("F[100,200] circle(0, 0, 1)")
    plans = CEM(ENV, CEMConfig(population=8, elites=2, iterations=2)).plan(never, X0, torch.Generator().manual_seed(0))
    assert plans.controls.shape == (8, ENV.horizon, 2) and torch.isfinite(plans.controls).all()


def test_refinement_keeps_the_best_finite_plan_not_a_nan_one(monkeypatch):
    controls = (0.3 * torch.randn((12, ENV.horizon, 2), generator=torch.Generator().manual_seed(0))).clamp(-0.9, 0.9)
    real = robustness(EASY, ENV.positions(ENV.rollout(X0[None].expand(12, -1), controls)))
    monkeypatch.setattr("ablate.methods.learned.robustness", _poisoned(robustness, [int(real.argmin())]))
    refined, _, steps = refine(ENV, EASY, X0, controls, learned_settings(refine_steps=0, refine_keep=1))
    assert steps == 0
    torch.testing.assert_close(refined[0], controls[int(real.argmax())], atol=1e-5, rtol=0)


def test_solver_best_start_skips_nan_initialisations(monkeypatch):
    config = SolverConfig(starts=2, inits=3)
    controls = 0.3 * torch.randn((1, 6, ENV.horizon, 2), generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    x0_all = X0.double().expand(1, 6, 2)
    import ablate.solver as solver

    real = solver.batch_robustness
    clean = real([EASY], ENV.positions(ENV.rollout(x0_all[0], controls[0]))[None])[0].view(2, 3)

    def with_nan(formulas, pos, tau=None):
        out = real(formulas, pos, tau=tau).clone()
        out[0, [0, 4]] = NAN  # init 0 of start 0, init 1 of start 1
        return out

    monkeypatch.setattr(solver, "batch_robustness", with_nan)
    sol = best_per_start(ENV, [EASY], x0_all, controls, config)
    expected = torch.stack([clean[0, 1:].max(), clean[1, [0, 2]].max()])
    torch.testing.assert_close(sol.robustness[0], expected)


class _MazeLike:
    """A simulated env whose plans are scored as given and 'executed' unchanged."""

    simulated = True

    @staticmethod
    def positions(states):
        return states

    @staticmethod
    def execute(x0, states, controls):
        return states


class _Fixed:
    """A method returning fixed predicted states (K, T+1, 2)."""

    name, device = "fixed", torch.device("cpu")

    def __init__(self, predicted):
        self.predicted = predicted

    def plan(self, formula, x0, generator, also_keep=None):
        return Plans(torch.zeros(len(self.predicted), 2, 2), self.predicted)


def test_maze_selection_never_executes_a_nan_plan():
    far, inside = torch.full((3, 2), 5.0), torch.zeros(3, 2)
    nan = torch.full((3, 2), NAN)
    item = EvalSpec(0, "F[0,2] circle(0, 0, 1)", 0, "val", np.zeros(2))
    rows = evaluate(_Fixed(torch.stack([nan, far, inside, nan])), _MazeLike(), [item], progress=False)
    assert rows[0]["best_rho"] == 1.0 and rows[0]["satisfied"]


class _RolledOut:
    """A non-simulated env whose 'rollout' is the planned controls as positions (K, T+1, 2)."""

    simulated = False

    @staticmethod
    def positions(states):
        return states

    @staticmethod
    def rollout(x0, controls):
        return controls


class _Plans:
    """A method whose controls (rolled out as above) and predicted states are given."""

    name, device = "given", torch.device("cpu")

    def __init__(self, controls, predicted):
        self.controls, self.predicted = controls, predicted

    def plan(self, formula, x0, generator, also_keep=None):
        return Plans(self.controls, self.predicted)


def test_one_nan_sample_neither_wins_nor_hides_the_satisfying_one():
    far, inside, nan = torch.full((3, 2), 5.0), torch.zeros(3, 2), torch.full((3, 2), NAN)
    item = EvalSpec(0, "F[0,2] circle(0, 0, 1)", 0, "val", np.zeros(2))
    method = _Plans(torch.stack([nan, far, inside, nan]), torch.stack([far, nan, inside, far]))
    row = evaluate(method, _RolledOut(), [item], progress=False)[0]
    assert row["best_rho"] == 1.0 and row["satisfied"]
    assert row["best_rho_predicted"] == 1.0 and row["satisfied_predicted"]
    all_nan = _Plans(torch.stack([nan, nan]), torch.stack([nan, nan]))
    row = evaluate(all_nan, _RolledOut(), [item], progress=False)[0]
    assert not row["satisfied"] and not row["satisfied_predicted"]  # nothing real: not satisfied


# ----------------------------------------------------------------------------- ablate plan


class _Planner:
    device = torch.device("cpu")

    class encoder:  # noqa: N801 - stands in for an encoder instance
        featurize = staticmethod(lambda f: f)
        collate = staticmethod(lambda items: items)
        to_device = staticmethod(lambda batch: batch)

    def __init__(self, states):
        self.states = states

    def sample(self, cond, x0, samples, ode_steps, generator=None, dtype=None):
        return torch.zeros(samples, 2, 2), self.states[:samples]


class _Linear2D:
    name, state_dim, simulated = "fake", 2, False
    scene = types.SimpleNamespace(dim=2)

    def __init__(self, states):
        self.states, self.drawn = states, {}

    def rollout(self, x0s, controls):
        return self.states[: len(controls)]

    @staticmethod
    def positions(states):
        return states

    def draw(self, ax, formula, trajectories, x0=None, title=None):
        self.drawn = {"trajectories": trajectories, "title": title}


def _fake_run(monkeypatch, states):
    env = _Linear2D(states)
    fit = types.ModuleType("ablate.fit")
    cfg = types.SimpleNamespace(eval=types.SimpleNamespace(samples=len(states), ode_steps=1))  # the run's
    fit.load_run = lambda folder: (cfg, _Planner(states), env)
    monkeypatch.setitem(sys.modules, "ablate.fit", fit)  # no Lightning import, no run folder
    return env


def test_plan_ranks_nan_rollouts_last(monkeypatch, tmp_path):
    nan, far, inside = torch.full((3, 2), NAN), torch.full((3, 2), 5.0), torch.zeros(3, 2)
    env = _fake_run(monkeypatch, torch.stack([nan, far, inside, nan]))
    config = PlanConfig(run=str(tmp_path), x0=[0, 0], samples=4, show=2, out=str(tmp_path / "p.png"))
    out, best, what, seconds = plan("F[0,2] circle(0, 0, 1)", config)
    assert best == 1.0 and what == "best robustness" and out.exists() and seconds["plan"] >= 0
    drawn = env.drawn["trajectories"]
    assert torch.isfinite(drawn).all() and torch.equal(drawn[0], inside) and torch.equal(drawn[1], far)


def test_plan_refuses_plans_whose_robustness_is_all_nan(monkeypatch, tmp_path):
    _fake_run(monkeypatch, torch.full((4, 3, 2), NAN))
    with pytest.raises(ValueError, match=r"every plan's robustness is nan from x0=\[0.0, 0.0\]: .*nothing drawn"):
        plan("F[0,2] circle(0, 0, 1)", PlanConfig(run=str(tmp_path), x0=[0, 0], out=str(tmp_path / "p.png")))
    assert not (tmp_path / "p.png").exists()


def test_plan_out_names_the_file_written(monkeypatch, tmp_path):
    _fake_run(monkeypatch, torch.zeros(4, 3, 2))
    folder = tmp_path / "figs"
    folder.mkdir()
    for out, expected in ((folder, folder / "plan.png"), (tmp_path / "best", tmp_path / "best.png"),
                          (tmp_path / "b.pdf", tmp_path / "b.pdf")):
        written, *_ = plan("F[0,2] circle(0, 0, 1)", PlanConfig(run=str(tmp_path), x0=[0, 0], out=str(out)))
        assert written == expected and expected.is_file(), (out, written)


def test_plan_checks_x0_length_against_the_env(monkeypatch, tmp_path):
    _fake_run(monkeypatch, torch.zeros(4, 3, 2))
    with pytest.raises(ValueError, match="x0 needs 2 numbers .* for fake, got 3"):
        plan("true", PlanConfig(run=str(tmp_path), x0=[0, 0, 0]))


@pytest.mark.parametrize("override, message", [
    ("x0=abc", "x0 must be a list of numbers like [x,y], got 'abc'"),
    ("x0=7", "x0 must be a list of numbers like [x,y], got 7"),
    ("x0=[1,abc]", "x0[1] is 'abc'"),
    ("x0=[nan,0]", "x0 must be finite; x0[0] is nan"),
    ("x0=[0,-inf]", "x0 must be finite; x0[1] is -inf"),
    ("x0=[]", "x0 is empty"),
    ("samples=0", "samples must be an integer >= 1, got 0"),
    ("samples=-5", "samples must be an integer >= 1, got -5"),
    ("ode_steps=0", "ode_steps must be an integer >= 1, got 0"),
    ("show=0", "show must be an integer >= 1, got 0"),
    ("seed=-1", "seed must be an integer in [0, 2^63), got -1"),
    ("precision=fp16", "precision must be one of auto, bf16, fp32, got 'fp16'"),
    ("x0=[1e300,0]", "x0[0] is 1e+300, beyond float32's range (+-3.4e+38)"),
    ("out=/nonexistent-folder/p.png", "out=/nonexistent-folder/p.png: the folder /nonexistent-folder does not exist"),
])
def test_plan_refuses_bad_settings_before_any_work(override, message, tmp_path, capsys):
    # the run folder does not exist: each error comes before anything is loaded
    argv = ["plan", "F[0,3] circle(0, 0, 1)", f"run={tmp_path / 'missing'}", "x0=[0,0]", override]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("ablate plan: error: ") and message in err, err


def test_rho_refuses_nan_positions_naming_file_and_place(tmp_path, capsys):
    path = tmp_path / "traj.npy"
    np.save(path, np.array([[[0.0, 0.0], [0.1, 0.1]], [[0.0, 0.0], [NAN, 0.1]]]))
    assert main(["stl", "rho", "F[0,1] circle(0, 0, 1)", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"ablate stl: error: {path}: positions must be finite, found nan at index (1, 1, 0) "
                   "(trajectory 1, step 1, coordinate 0); 1 of 8 values are not finite")
