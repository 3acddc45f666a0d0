"""Knot planning (model.knots): the interpolation, and a knot planner that trains and samples."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ablate.config import compose
from ablate.config_rules import ConfigValueError, check
from ablate.data.shards import load_dataset
from ablate.factory import build_planner, data_module
from ablate.stl import parse
from backbones import make
from backbones.knots import Knots, interpolation_matrix, knot_times

from planners import SMALL


@pytest.mark.parametrize("kind", ["linear", "cubic"])
def test_interpolation_passes_through_the_knots(kind) -> None:
    w = interpolation_matrix(10, 4, kind)  # knots at rows 0, 3, 6, 9
    assert w.shape == (10, 4)
    knots = torch.randn(2, 4, 3)
    rows = torch.einsum("tk,bkc->btc", w, knots)
    torch.testing.assert_close(rows[:, [0, 3, 6, 9]], knots)  # the endpoints among them
    torch.testing.assert_close(w.sum(1), torch.ones(10))  # constants stay constant


@pytest.mark.parametrize("kind", ["linear", "cubic"])
def test_a_straight_line_stays_straight(kind) -> None:
    times = torch.as_tensor(knot_times(64, 8), dtype=torch.float32)  # 0, 9, ..., 63
    start, velocity = torch.tensor([1.0, -2.0]), torch.tensor([0.5, 0.25])
    rows = torch.einsum("tk,kc->tc", interpolation_matrix(64, 8, kind), start + times[:, None] * velocity)
    torch.testing.assert_close(rows, start + torch.arange(64.0)[:, None] * velocity)


def test_linear_interpolation_is_numpys() -> None:
    knots = np.random.default_rng(0).normal(size=5)
    times = knot_times(17, 5)
    expected = np.interp(np.arange(17), times, knots)
    got = interpolation_matrix(17, 5, "linear").double().numpy() @ knots
    np.testing.assert_allclose(got, expected, atol=1e-6)
    assert times[0] == 0 and times[-1] == 16


def test_a_wrapped_backbone_fits_knots_by_least_squares() -> None:
    wrapper = Knots(make("flow", channels=2, horizon=8, cond_dim=4, dim=8, net="mlp"), 64, 8)
    line = torch.arange(64.0)[None, :, None] * torch.tensor([0.5, -1.0])  # (1, 64, 2)
    knots = wrapper.to_knots(line)
    assert knots.shape == (1, 8, 2)
    torch.testing.assert_close(wrapper.interpolate(knots), line, atol=1e-4, rtol=0)
    assert wrapper.sample(torch.zeros(3, 4), steps=2).shape == (3, 64, 2)


def test_bad_knot_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="model.knots=1: must be 0 .off. or from 2 to the horizon, 64"):
        interpolation_matrix(64, 1)
    with pytest.raises(ValueError, match="model.knots=65"):
        interpolation_matrix(64, 65)
    with pytest.raises(ValueError, match="model.knot_interpolation=quadratic"):
        interpolation_matrix(64, 8, "quadratic")
    with pytest.raises(ConfigValueError, match=r"model.knots=1: must be 0 \(off\) or the number of knots, >= 2"):
        check(compose(["model.knots=1"]))
    with pytest.raises(ConfigValueError, match="model.knot_interpolation=spline"):
        check(compose(["model.knot_interpolation=spline"]))
    with pytest.raises(ValueError, match="needs an unguided backbone .flow, ddpm., not 'ctg'"):
        Knots(make("ctg", channels=2, horizon=8, cond_dim=4, dim=8, net="mlp"), 64, 8)


def test_a_knot_planner_trains_one_step_and_plans_piecewise_lines(tiny_data) -> None:
    cfg = compose([*SMALL, "model.knots=8", f"data.path={tiny_data}", "trainer.batch_size=4"])
    manifest, _, _ = load_dataset(tiny_data)
    planner, env = build_planner(cfg, manifest["stats"])
    assert isinstance(planner.backbone, Knots) and planner.backbone.inner.horizon == 8
    batch = next(iter(data_module(cfg, tiny_data, planner).train_dataloader()))
    before = [p.detach().clone() for p in planner.backbone.inner.parameters()]
    optimizer = torch.optim.Adam(planner.parameters(), lr=1e-3)
    loss = planner._loss(batch, "val")  # "val": no trainer to stop on a non-finite loss
    loss.backward()
    optimizer.step()
    assert torch.isfinite(loss)
    assert any(not torch.equal(a, b) for a, b in zip(before, planner.backbone.inner.parameters()))
    planner.eval()
    cond = planner.encoder.collate([planner.encoder.featurize(parse(batch["formula"][0]))])
    controls, states = planner.sample(cond, torch.zeros(2), samples=3, steps=2)
    assert controls.shape == (3, env.horizon, 2) and states.shape == (3, env.horizon + 1, 2)
    # rows (u_t, x_{t+1}) are linear between the knots at rows 0, 9, ..., 63
    rows = torch.cat([controls, states[:, 1:]], dim=-1)
    bend = (rows[:, 2:] - 2 * rows[:, 1:-1] + rows[:, :-2]).abs().amax(dim=(0, 2))  # at rows 1 .. 62
    knots = {9 * j for j in range(1, 7)}
    assert all(bend[t - 1] < 1e-4 for t in range(1, 63) if t not in knots)
    assert max(bend[t - 1] for t in knots) > 1e-3
