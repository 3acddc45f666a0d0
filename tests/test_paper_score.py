"""The paper's score (the reference code's success test) against hand-computed cases and
against a step-by-step evaluation of the reference's semantics."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import envs
from ablate.evaluate import EvalSpec, evaluate, summarize
from ablate.paper_score import REFERENCE_TAU, paper_scores, reference_tau
from ablate.stl import Always, And, Atom, Box, Eventually, Not, Or, TrueF, Until, parse, robustness
from ablate.stl.reference import EMPTY, reference_robustness
from envs.linear import LinearEnv
from tests.strategies import formulas, trace


def still(*xy: float, steps: int = 6) -> torch.Tensor:
    """One trajectory (1, steps, 2) standing at ``xy``."""
    return torch.tensor(xy, dtype=torch.float64).expand(1, steps, 2).clone()


def test_a_near_miss_counts_for_the_paper_and_not_for_us() -> None:
    # 1.05 from a goal of radius 1 for the whole window: exact robustness -0.05 (a miss). The
    # reference: r^2 - d^2 = 1 - 1.1025 = -0.1025 at each of the 4 steps F[0,4] reads (0..3),
    # soft max with tau 10: -0.1025 + ln(4)/10 = 0.0361 > 0 (a hit).
    f = parse("F[0,4] circle(0, 0, 1)")
    states = still(1.05, 0.0)  # (1, 6, 2): the linear env's states are positions
    assert robustness(f, states).item() == pytest.approx(-0.05)
    paper = paper_scores(f, envs.make("linear"), states, REFERENCE_TAU["linear"])
    assert paper.item() == pytest.approx(-0.1025 + math.log(4) / 10, abs=1e-6)
    assert paper.item() > 0


def test_until1_holds_where_the_right_side_never_does() -> None:
    # left !door, 2 from a door of radius 1: d^2 - r^2 = 3 at each step; right: a key 10 away,
    # never reached (1 - 100 = -99). Until1 = UntimedUntil | G[0,5] left: G reads steps 0..2 of
    # the 3: soft min 3 - ln(3)/10; the untimed until is about -99 and adds nothing.
    f = parse("!circle(2, 0, 1) U[0,5] circle(10, 0, 1)")
    pos = still(0.0, 0.0, steps=3)
    assert reference_robustness(f, pos, 10.0, until1=True).item() == pytest.approx(3 - math.log(3) / 10, abs=1e-6)
    plain = reference_robustness(f, pos, 10.0).item()  # the untimed Until: fails
    assert plain == pytest.approx(-99 + math.log(3) / 10, abs=1e-3)
    assert robustness(f, pos).item() < 0  # the paper's semantics: right side needed


def test_a_maze_goal_is_a_disk_of_radius_one_in_world_units() -> None:
    cell = parse("F[0,1] box(0, 0, 1)")  # F[0,1]: step 0 only (b excluded)
    off = still(0.9, 0.0)  # 0.9 cells east of the cell's centre: outside the cell (half side 0.5)
    assert robustness(cell, off).item() == pytest.approx(-0.4)
    # PointMaze: a cell is 1 world unit; the disk: 1 - 0.9^2 = 0.19
    assert paper_scores(cell, envs.make("pointmaze"), off, 5000.0).item() == pytest.approx(0.19, abs=1e-5)
    # AntMaze: a cell is 4 m; 0.9 cells = 3.6 m: 1 - 12.96; 0.2 cells = 0.8 m: 1 - 0.64 = 0.36
    ant = envs.make("antmaze")
    assert paper_scores(cell, ant, off, 5000.0).item() == pytest.approx(1 - 3.6**2, abs=1e-4)
    assert paper_scores(cell, ant, still(0.2, 0.0), 5000.0).item() == pytest.approx(0.36, abs=1e-5)


def test_windows_are_slices_and_empty_ones_give_the_reference_value() -> None:
    pos = torch.tensor([[[0.0, 0.0], [5.0, 0.0], [5.0, 0.0]]], dtype=torch.float64)
    at = parse("circle(5, 0, 1)")
    assert reference_robustness(Eventually(0, 1, at), pos, 1e4).item() == pytest.approx(-24)  # step 0 only
    assert reference_robustness(Eventually(0, 2, at), pos, 1e4).item() == pytest.approx(1, abs=1e-3)
    assert reference_robustness(Always(2, 2, at), pos, 10.0).item() == EMPTY  # [2, 2): no step
    assert reference_robustness(Eventually(5, 9, at), pos, 10.0).item() == EMPTY  # past the trace end
    assert reference_robustness(Always(0, 9, at), pos, 10.0).item() < 0  # clipped at the end, not empty


# ----------------------------------------------------------------------------- step by step


def naive(node, pos: torch.Tensor, tau: float, until1: bool) -> torch.Tensor:
    """The reference's semantics at every step, one step at a time: (B, L) from (B, L, 2)."""
    B, L = pos.shape[:2]

    def smax(x):
        return torch.logsumexp(x * tau, -1) / tau

    def smin(x):
        return -smax(-x)

    def window(s, a, b, soft):  # s: (B, L) the signal windowed
        cols = []
        for t in range(L):
            lo, hi = min(t + a, L), min(t + b, L)
            cols.append(soft(s[:, lo:hi]) if hi > lo else torch.full((B,), EMPTY, dtype=pos.dtype))
        return torch.stack(cols, 1)

    def untimed(left, right):
        ls, rs = naive(left, pos, tau, until1), naive(right, pos, tau, until1)
        inner = torch.stack([smin(torch.stack([rs[:, u], smin(ls[:, : u + 1])], -1)) for u in range(L)], 1)
        return torch.stack([smax(inner[:, t:]) for t in range(L)], 1)

    if isinstance(node, TrueF):
        return torch.full((B, L), math.inf, dtype=pos.dtype)
    if isinstance(node, Atom):
        r = node.size / 2 if isinstance(node, Box) else node.size
        return r**2 - ((pos - pos.new_tensor(node.center)) ** 2).sum(-1)
    if isinstance(node, Not):
        return -naive(node.child, pos, tau, until1)
    if isinstance(node, (And, Or)):
        stacked = torch.stack([naive(c, pos, tau, until1) for c in node.args], -1)
        return smin(stacked) if isinstance(node, And) else smax(stacked)
    if isinstance(node, (Eventually, Always)):
        return window(naive(node.child, pos, tau, until1), node.a, node.b,
                      smax if isinstance(node, Eventually) else smin)
    assert isinstance(node, Until)
    left = naive(node.left, pos, tau, until1)
    if until1:
        return smax(torch.stack([untimed(node.left, node.right), window(left, node.a, node.b, smin)], -1))
    if node.a == 0:
        return untimed(node.left, node.right)
    reach = window(naive(node.right, pos, tau, until1), node.a, node.b, smax)
    kept = window(untimed(node.left, node.right), 0, node.a, smin)
    return smin(torch.stack([reach, kept], -1))


@settings(max_examples=80, deadline=None)
@given(formulas, st.integers(0, 10_000), st.sampled_from([1.0, 10.0, 500.0]), st.booleans())
def test_the_reference_robustness_matches_a_step_by_step_evaluation(f, seed, tau, until1) -> None:
    pos = trace(seed, batch=4, length=12)
    torch.testing.assert_close(reference_robustness(f, pos, tau, until1), naive(f, pos, tau, until1)[:, 0])


@pytest.mark.parametrize("text", [
    "F[0,3] G[0,2] circle(0, 0, 1)",
    "F[1,6] (circle(1, 0, 1) & F[0,4] (box(-1, 1, 1) | G[2,5] !circle(0, 1, 0.5)))",
    "G[0,9] !circle(0, 0, 1) & (!circle(1, 1, 1) U[2,7] circle(-1, 0, 1))",
    "F[0,5] (!circle(1, 1, 1) U[0,3] circle(-1, 0, 1))",
])
@pytest.mark.parametrize("until1", [False, True])
def test_nested_windows_match_the_step_by_step_evaluation(text, until1) -> None:
    f, pos = parse(text), trace(3, batch=8, length=12)
    for tau in (1.0, 10.0):
        torch.testing.assert_close(reference_robustness(f, pos, tau, until1), naive(f, pos, tau, until1)[:, 0])


# ----------------------------------------------------------------------------- in the evaluation


def test_evaluations_record_the_paper_score_per_specification_and_per_split() -> None:
    from tests.test_eval_formulas import Recorder, _items

    env = envs.make("linear")
    items = _items(env, 4)
    rows = evaluate(Recorder(env), env, items, progress=False)
    ood = evaluate(Recorder(env), env, items, ood=3, shuffle=True, progress=False)
    for row in rows:
        assert row["satisfied_paper"] == (row["best_rho_paper"] > 0)
    # scored on the original formula, as the reference does: OOD copies and order change nothing
    assert [r["best_rho_paper"] for r in rows] == [r["best_rho_paper"] for r in ood]
    summary = summarize(rows)["val"]
    assert summary["satisfaction_paper"] == np.mean([r["satisfied_paper"] for r in rows])
    assert set(summary["per_template_paper"]) == set(summary["per_template"])


def test_the_temperature_is_the_reference_s_per_env_unless_set() -> None:
    names = ("linear", "dubins", "pointmaze", "antmaze", "panda")
    assert [reference_tau(envs.make(e)) for e in names] == [10, 10, 5000, 5000, 500]
    assert reference_tau("linear", 3.0) == 3.0

    @dataclass(frozen=True)
    class Toy(envs.Env):
        name: ClassVar[str] = "toy"

    @dataclass(frozen=True)
    class Shifted(LinearEnv):  # derives from Linear: Linear's temperature and units
        name: ClassVar[str] = "linear-shifted"

    assert reference_tau(Toy()) is None and reference_tau(Shifted()) == 10
    with pytest.raises(ValueError, match="tau"):
        reference_robustness(parse("circle(0,0,1)"), still(0.0, 0.0), 0.0)


@dataclass(frozen=True)
class Unknown(envs.Env):
    """A single integrator the reference does not have (not derived from its Linear)."""

    name: ClassVar[str] = "unknown"
    state_dim: ClassVar[int] = 2
    control_dim: ClassVar[int] = 2
    integrate = LinearEnv.integrate


def test_an_env_the_reference_does_not_have_records_no_paper_score_unless_given_a_tau() -> None:
    from tests.test_eval_formulas import Recorder, _items

    items = _items(envs.make("linear"), 2)
    rows = evaluate(Recorder(Unknown()), Unknown(), items, progress=False)
    assert all(r["best_rho_paper"] is None and r["satisfied_paper"] is None for r in rows)
    assert summarize(rows)["val"]["satisfaction_paper"] is None
    given = evaluate(Recorder(Unknown()), Unknown(), items, progress=False, paper_tau=10.0)
    linear = evaluate(Recorder(envs.make("linear")), envs.make("linear"), items, progress=False)
    assert [r["best_rho_paper"] for r in given] == [r["best_rho_paper"] for r in linear]


def test_the_tidy_table_carries_the_paper_score_as_a_rate(tmp_path) -> None:
    from ablate.evaluate import write_results
    from reports.gather import gather
    from tests.test_eval_formulas import Recorder, _items

    env = envs.make("linear")
    rows = evaluate(Recorder(env), env, _items(env, 4), progress=False)
    for row, satisfied in zip(rows, (True, False, True, True)):  # a known rate: 3 of 4
        row["satisfied_paper"] = satisfied
    (tmp_path / "run").mkdir()
    write_results(tmp_path / "run", rows, summarize(rows), {"samples": 4})
    (paper,) = [r for r in gather(tmp_path).rows if r["metric"] == "satisfaction_paper"]
    assert (paper["value"], paper["successes"], paper["trials"]) == (0.75, 3, 4) and paper["ci_low"] < 0.75
