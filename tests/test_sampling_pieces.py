"""More samples than fit at once: the learned method draws them in pieces and keeps only the
candidates of each, so memory stays bounded and every recorded best is the whole set's."""

from __future__ import annotations

import numpy as np
import torch

import envs
from ablate.evaluate import EvalSpec, evaluate
from ablate.methods import learned
from ablate.methods.learned import Learned, LearnedConfig, candidates, chunk_sizes
from ablate.stl import parse
from envs.linear import LinearEnv

FORMULAS = ["F[0,20] circle(0.5, 0.5, 0.4)", "G[0,30] !circle(0, 0, 0.3) & F[10,40] circle(-0.5, 0.2, 0.3)",
            "(F[0,20] circle(0.5, 0.5, 0.4)) & (F[20,60] circle(-0.5, -0.5, 0.4))"]


class Encoder:
    def featurize(self, formula):
        return formula

    def collate(self, items):
        return items

    def to_device(self, batch, device):
        return batch


class PlannerOneByOne:
    """Draws each plan from the generator by itself, so the set drawn does not depend on how
    the samples are split; predicted states are the rollout plus noise (they differ from it)."""

    device = torch.device("cpu")
    encoder = Encoder()

    def __init__(self, env) -> None:
        self.env, self.sizes = env, []

    def sample(self, cond, x0, samples, steps, generator=None, formula=None, env=None, dtype=None):
        self.sizes.append(samples)
        e = self.env
        drawn = [(torch.randn(e.horizon, e.control_dim, generator=generator),
                  0.3 * torch.randn(e.horizon + 1, e.state_dim, generator=generator)) for _ in range(samples)]
        controls, noise = (torch.stack(part) for part in zip(*drawn))
        return controls, e.rollout(x0[None].expand(samples, -1), controls) + noise


def config(samples: int, refine_steps: int = 0) -> LearnedConfig:
    return LearnedConfig(samples=samples, ode_steps=1, refine_steps=refine_steps, refine_keep=4, refine_lr=0.05,
                         refine_stop_rho=None, refine_check_every=5, precision="fp32")


def items() -> list[EvalSpec]:
    return [EvalSpec(i, f, 0, "val", np.zeros(2, dtype=np.float32)) for i, f in enumerate(FORMULAS)]


def test_pieces_split_the_count():
    assert chunk_sizes(10, 4) == [4, 4, 2] and chunk_sizes(8, 4) == [4, 4] and chunk_sizes(3, 4) == [3]


def test_evaluation_in_pieces_gives_the_rows_of_one_piece(monkeypatch) -> None:
    env = envs.make("linear")
    whole = evaluate(Learned(env, PlannerOneByOne(env), config(40)), env, items(), seed=1, progress=False)
    monkeypatch.setattr(learned, "SAMPLE_CHUNK", 7)
    monkeypatch.setattr(learned, "CHUNK_KEEP", 1)  # only the best of each piece by each score stays
    planner = PlannerOneByOne(env)
    pieces = evaluate(Learned(env, planner, config(40)), env, items(), seed=1, progress=False)
    assert planner.sizes == [7, 7, 7, 7, 7, 5] * len(FORMULAS)
    timings = ("seconds", "seconds_total")
    assert [{k: v for k, v in r.items() if k not in timings} for r in pieces] == \
        [{k: v for k, v in r.items() if k not in timings} for r in whole]
    assert any(r["best_rho_predicted"] != r["best_rho"] for r in whole)  # three distinct bests compared


def test_refinement_starts_from_the_whole_sets_best(monkeypatch) -> None:
    env = envs.make("linear")
    formula, x0, gen = parse(FORMULAS[0]), torch.tensor([0.9, -0.9]), lambda: torch.Generator().manual_seed(3)
    whole = Learned(env, PlannerOneByOne(env), config(30, refine_steps=3)).plan(formula, x0, gen())
    monkeypatch.setattr(learned, "SAMPLE_CHUNK", 8)
    monkeypatch.setattr(learned, "CHUNK_KEEP", 1)  # the 4 best of each piece: refine_keep
    pieces = Learned(env, PlannerOneByOne(env), config(30, refine_steps=3)).plan(formula, x0, gen())
    assert len(pieces.controls) < len(whole.controls)  # pieces keep only candidates
    assert torch.allclose(pieces.controls[-4:], whole.controls[-4:])  # the same 4 refined plans


def test_a_million_samples_are_drawn_a_piece_at_a_time() -> None:
    env = LinearEnv(horizon=6)  # short plans: the count, not their length, is what is tested

    class Fast(PlannerOneByOne):
        def sample(self, cond, x0, samples, steps, generator=None, formula=None, env=None, dtype=None):
            self.sizes.append(samples)
            controls = torch.randn(samples, self.env.horizon, self.env.control_dim, generator=generator)
            return controls, self.env.rollout(x0[None].expand(samples, -1), controls)

    planner = Fast(env)
    plans = Learned(env, planner, config(10**6)).plan(parse("F[0,6] circle(0.5, 0.5, 0.4)"), torch.zeros(2),
                                                     torch.Generator())
    assert max(planner.sizes) == learned.SAMPLE_CHUNK and sum(planner.sizes) == 10**6
    assert len(plans.controls) <= len(planner.sizes) * (learned.CHUNK_KEEP + 1)


def test_candidates_keep_the_first_of_tied_bests() -> None:
    env = envs.make("linear")
    controls = torch.zeros(5, env.horizon, env.control_dim)  # five identical plans
    states = env.rollout(torch.zeros(5, 2), controls)
    keep = candidates(env, parse(FORMULAS[0]), torch.zeros(2), controls, states, top=1, also_keep=lambda c, p: [3])
    assert {0, 3} <= set(keep.tolist()) and keep.tolist() == sorted(keep.tolist())  # topk may add another tie
