"""Backbones: every registered one trains a step and samples; the U-Net's contract; flow and DDPM
math against closed forms (networks replaced by exact stubs); guidance as an argument."""

from __future__ import annotations

import math

import pytest
import torch

import backbones
from backbones import BACKBONES, Backbone, SamplerStep
from backbones.ddpm import DDPM
from backbones.flow import FlowMatching
from backbones.guidance import gradient_guide
from backbones.mlp import TrajectoryMLP
from backbones.networks import NETWORKS, make_network
from backbones.unet import TemporalUNet

SMALL = {"channels": 2, "horizon": 16, "cond_dim": 6, "dim": 8}  # dim 8: GroupNorm(8) divides every width


@pytest.fixture(autouse=True)
def _seed() -> None:
    torch.manual_seed(0)


def seeded(seed: int = 1) -> torch.Generator:
    """A fresh generator: two samplers given ``seeded()`` draw the same noise."""
    return torch.Generator().manual_seed(seed)


# -- registry and shared interface


@pytest.mark.parametrize("name", sorted(backbones.BACKBONES))
def test_every_backbone_trains_a_step_and_samples(name: str) -> None:
    model = backbones.make(name, **SMALL)
    assert type(model).__module__ == f"backbones.{name}"  # config name = registry key = file name
    x1, cond = torch.randn(3, 16, 2), torch.randn(3, 6)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    loss = model.loss(x1, cond)
    loss.backward()
    assert loss.ndim == 0 and torch.isfinite(loss)
    for pname, p in model.named_parameters():
        if pname.startswith("scorer."):
            continue  # LTLDoG's score predictor trains through auxiliary_loss (tests/test_ltldog.py)
        assert p.grad is not None and torch.isfinite(p.grad).all(), pname
    before = [p.detach().clone() for p in model.parameters()]
    opt.step()
    assert any(not torch.equal(b, p) for b, p in zip(before, model.parameters()))
    for steps in (1, 2, 10):
        x = model.sample(cond, steps=steps, generator=seeded())
        assert x.shape == (3, 16, 2) and torch.isfinite(x).all()


@pytest.mark.parametrize("name,net", [(b, n) for b in sorted(backbones.BACKBONES) for n in sorted(NETWORKS)])
def test_every_backbone_trains_on_every_network(name: str, net: str) -> None:
    model = backbones.make(name, **SMALL, net=net)
    assert type(model.net) is type(make_network(net, 2, 16, 6, 8))
    x1, cond = torch.randn(3, 16, 2), torch.randn(3, 6)
    model.loss(x1, cond).backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in model.net.parameters())
    assert model.sample(cond, steps=2, generator=seeded()).shape == (3, 16, 2)


def test_unknown_network_lists_the_choices() -> None:
    with pytest.raises(ValueError, match=r"unknown network 'cnn'; choose one of mlp, unet$"):
        backbones.make("flow", **SMALL, net="cnn")


def test_unknown_name_lists_the_choices() -> None:
    with pytest.raises(ValueError, match="unknown backbone 'nope'") as err:
        backbones.make("nope")
    assert all(name in str(err.value) for name in ("ddpm", "flow"))


@pytest.mark.parametrize("name", sorted(backbones.BACKBONES))
def test_guidance_is_an_argument(name: str) -> None:
    model = backbones.make(name, **SMALL)
    cond = torch.randn(3, 6)
    plain = model.sample(cond, steps=10, generator=seeded())
    zero = model.sample(cond, steps=10, guide=lambda x, t: torch.zeros_like(x), generator=seeded())
    shifted = model.sample(cond, steps=10, guide=lambda x, t: torch.ones_like(x), generator=seeded())
    assert torch.equal(plain, model.sample(cond, steps=10, generator=seeded()))
    assert torch.equal(plain, zero)
    assert (shifted - plain).abs().max() > 1e-3


@pytest.mark.parametrize("name", sorted(backbones.BACKBONES))
def test_guide_sees_normalised_time_and_can_differentiate(name: str) -> None:
    model, seen = backbones.make(name, **SMALL), []

    def guide(x: torch.Tensor, step: SamplerStep) -> torch.Tensor:
        seen.append(step.t)
        x = x.requires_grad_()
        return -torch.autograd.grad(x.square().sum(), x)[0]

    model.sample(torch.randn(2, 6), steps=5, guide=guide)
    assert len(seen) == 5 and all(t.shape == (2,) and 0 <= t.min() and t.max() <= 1 for t in seen)


@pytest.mark.parametrize("name", sorted(backbones.BACKBONES))
def test_the_sampler_hands_the_guide_its_step_index_and_count(name: str) -> None:
    model, seen = backbones.make(name, **SMALL), []

    def guide(x: torch.Tensor, step: SamplerStep) -> torch.Tensor:
        seen.append(step)
        return torch.zeros_like(x)

    model.sample(torch.randn(2, 6), steps=10, guide=guide, generator=seeded())
    assert [(s.index, s.total) for s in seen] == [(i, 10) for i in range(10)]
    times = [float(s.t[0]) for s in seen]
    if name == "ddpm":  # strided training steps k / K, descending
        assert times == pytest.approx([k / model.steps for k in model.timesteps(10)])
    else:  # Euler step i at t = i / N
        assert times == pytest.approx([i / 10 for i in range(10)])


@pytest.mark.parametrize("steps,guide_steps,expected", [(10, 3, [7, 8, 9]), (4, 10, [0, 1, 2, 3]), (5, 0, [])])
def test_gradient_guidance_runs_at_the_samplers_last_steps(steps, guide_steps, expected) -> None:
    model, active, evaluations = FlowMatching(**SMALL), [], []

    def cost(rows: torch.Tensor) -> torch.Tensor:
        evaluations.append(1)
        return rows.square().sum(dim=(1, 2))

    inner = gradient_guide(cost, guide_steps=guide_steps, iters=2, lr=0.1)

    def recording(x: torch.Tensor, step: SamplerStep) -> torch.Tensor:
        before = len(evaluations)
        out = inner(x, step)
        if len(evaluations) > before:
            assert len(evaluations) - before == 2  # iters gradient steps at an active step
            active.append(step.index)
        else:
            assert torch.equal(out, torch.zeros_like(x))
        return out

    model.sample(torch.randn(3, 6), steps=steps, guide=recording, generator=seeded())
    assert active == expected


def test_gradient_guidance_corrects_the_euler_step_to_the_descended_sample() -> None:
    """At an active step the correction is N * (y - x): the Euler update lands on y + v / N."""
    guide = gradient_guide(lambda rows: rows.square().sum(dim=(1, 2)), guide_steps=1, iters=1, lr=0.25)
    x = torch.randn(2, 16, 2)
    step = SamplerStep(index=9, total=10, t=torch.full((2,), 0.9))
    y = x - 0.25 * 2 * x  # one gradient step on |x|^2
    assert torch.allclose(guide(x, step) / 10, y - x, atol=1e-6)
    assert torch.equal(guide(x, SamplerStep(8, 10, torch.full((2,), 0.8))), torch.zeros_like(x))


def test_every_backbone_is_a_backbone_and_declares_its_capabilities() -> None:
    assert {"ctg", "ddpm", "flow", "ltldog"} <= set(BACKBONES)
    for name in BACKBONES:
        assert issubclass(BACKBONES[name], Backbone), name
    assert {name for name in BACKBONES if BACKBONES[name].guided} == {"ctg", "ltldog"}
    flow = backbones.make("flow", **SMALL)
    assert flow.auxiliary_loss(torch.randn(2, 16, 2), ["F[0,5] a"], None) is None
    with pytest.raises(NotImplementedError, match="backbone 'flow' is not guided"):
        flow.guide(None, None, torch.zeros(2), None, 10)
    with pytest.raises(TypeError, match="abstract"):
        Backbone()


def test_a_backbone_must_subclass_backbone_and_live_in_its_file() -> None:
    class Stray(torch.nn.Module):
        name = "stray"

    with pytest.raises(TypeError, match="not a subclass of backbones.Backbone"):
        backbones.register(Stray)

    class Misplaced(FlowMatching):
        name = "elsewhere"

    with pytest.raises(ValueError, match="named 'elsewhere' but lives in test_backbones.py"):
        backbones.register(Misplaced)
    assert "stray" not in BACKBONES and "elsewhere" not in BACKBONES


# -- the U-Net


def test_unet_rejects_a_horizon_not_divisible_by_8() -> None:
    net = TemporalUNet(channels=2, cond_dim=6, dim=8)
    with pytest.raises(ValueError, match="divisible by 8, got T = 12"):
        net(torch.randn(1, 12, 2), torch.zeros(1), torch.zeros(1, 6))
    with pytest.raises(ValueError, match="divisible by 8"):
        backbones.make("flow", **{**SMALL, "horizon": 20})


def test_unet_output_depends_on_input_time_and_condition() -> None:
    net = TemporalUNet(channels=2, cond_dim=6, dim=8)
    x, t, cond = torch.randn(2, 16, 2), torch.tensor([0.3, 0.7]), torch.randn(2, 6)
    out = net(x, t, cond)
    assert out.shape == (2, 16, 2)
    for changed in (net(x + 0.5, t, cond), net(x, t + 0.01, cond), net(x, t, cond + 0.5)):
        assert (changed - out).abs().max() > 1e-5
    # batch rows are independent: row 0's output does not see row 1's time or condition
    other = net(x, torch.tensor([0.3, 0.1]), torch.cat([cond[:1], -cond[1:]]))
    assert torch.allclose(other[0], out[0], atol=1e-6) and not torch.allclose(other[1], out[1])


def test_unet_size_at_dim_32() -> None:
    count = sum(p.numel() for p in TemporalUNet(channels=4, cond_dim=256 + 32, dim=32).parameters())
    assert 4.0e6 < count < 5.0e6, count


# -- the trajectory MLP


def test_mlp_output_depends_on_input_time_and_condition_per_row() -> None:
    net = TrajectoryMLP(channels=2, horizon=16, cond_dim=6, dim=8)
    x, t, cond = torch.randn(2, 16, 2), torch.tensor([0.3, 0.7]), torch.randn(2, 6)
    out = net(x, t, cond)
    assert out.shape == (2, 16, 2)
    for changed in (net(x + 0.5, t, cond), net(x, t + 0.01, cond), net(x, t, cond + 0.5)):
        assert (changed - out).abs().max() > 1e-5
    # every output row may depend on every input row (the whole trajectory is one vector) ...
    late = x.clone()
    late[:, -1] += 1.0
    assert (net(late, t, cond)[:, 0] - out[:, 0]).abs().max() > 1e-5
    # ... but batch rows stay independent
    other = net(torch.cat([x[:1], -x[1:]]), torch.tensor([0.3, 0.1]), torch.cat([cond[:1], -cond[1:]]))
    assert torch.allclose(other[0], out[0], atol=1e-6) and not torch.allclose(other[1], out[1])


def test_mlp_is_built_for_one_horizon() -> None:
    net = TrajectoryMLP(channels=2, horizon=16, cond_dim=6, dim=8)
    with pytest.raises(ValueError, match="built for horizon 16, got T = 12"):
        net(torch.randn(1, 12, 2), torch.zeros(1), torch.zeros(1, 6))
    assert backbones.make("flow", **{**SMALL, "horizon": 20}, net="mlp").horizon == 20  # any horizon


def test_mlp_size_at_dim_16() -> None:
    hidden, emb, rows = 256, 64, 64 * 4  # 16 x dim, 4 x dim, T x C
    count = sum(p.numel() for p in TrajectoryMLP(channels=4, horizon=64, cond_dim=288, dim=16).parameters())
    expected = ((16 * emb + emb) + (emb * emb + emb)) + ((288 * emb + emb) + (emb * emb + emb)) \
        + (rows * hidden + hidden) + 3 * (2 * hidden + 2 * (hidden * hidden + hidden) + emb * hidden + hidden) \
        + (2 * hidden + hidden * rows + rows)
    assert count == expected


# -- flow matching math


def test_flow_euler_step_with_a_constant_velocity() -> None:
    model, v = FlowMatching(**SMALL), torch.randn(16, 2)
    model.velocity = lambda x, t, cond: v.expand_as(x)
    cond = torch.randn(3, 6)
    x0 = torch.randn((3, 16, 2), generator=seeded())
    assert torch.equal(model.sample(cond, steps=1, generator=seeded()), x0 + v)
    assert torch.allclose(model.sample(cond, steps=7, generator=seeded()), x0 + v, atol=1e-6)


def test_flow_loss_regresses_x1_minus_x0_at_grid_times() -> None:
    model, x1, cond = FlowMatching(**SMALL, train_steps=7), torch.randn(4, 16, 2), torch.randn(4, 6)
    torch.manual_seed(5)
    loss = model.loss(x1, cond)
    torch.manual_seed(5)  # the same draws, in the documented order
    x0 = torch.randn_like(x1)
    t = torch.randint(0, 7, (4,)).float() / 7
    xt = t[:, None, None] * x1 + (1 - t[:, None, None]) * x0
    assert torch.allclose(loss, (model.net(xt, t, cond) - (x1 - x0)).square().mean())


def test_flow_training_times_lie_on_the_grid() -> None:
    model, seen = FlowMatching(**SMALL, train_steps=7), []
    model.velocity = lambda x, t, cond: seen.append(t) or torch.zeros_like(x)
    x1 = torch.randn(300, 16, 2)
    loss = model.loss(x1, torch.zeros(300, 6))
    k = seen[0] * 7
    assert torch.allclose(k, k.round(), atol=1e-5) and k.min() >= 0 and k.max() <= 6
    assert len(k.round().unique()) == 7
    assert abs(loss.item() - (x1.square().mean().item() + 1)) < 0.05  # E|x1 - x0|^2 with zero velocity


def test_flow_point_mass_velocity_lands_on_the_point() -> None:
    model, mu = FlowMatching(**SMALL), torch.randn(16, 2)
    model.velocity = lambda x, t, cond: (mu - x) / (1 - t)[:, None, None]
    for steps in (1, 3, 100):
        assert torch.allclose(model.sample(torch.zeros(5, 6), steps=steps), mu.expand(5, 16, 2), atol=1e-4)


def test_flow_gaussian_velocity_follows_the_closed_form_flow_map() -> None:
    """Linear path from N(0, I) to N(mu, sigma^2 I): x_t = t mu + s_t x0, s_t = sqrt((1-t)^2 + t^2 sigma^2),
    v(x, t) = mu + (s_t' / s_t)(x - t mu); so Euler's end point approaches mu + sigma x0."""
    model, mu, sigma = FlowMatching(**SMALL), torch.randn(16, 2), 0.5

    def velocity(x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        t = t[:, None, None]
        s2 = (1 - t) ** 2 + t**2 * sigma**2
        return mu + (t * sigma**2 - (1 - t)) / s2 * (x - t * mu)

    model.velocity = velocity
    target = mu + sigma * torch.randn((4, 16, 2), generator=seeded())
    err = {n: (model.sample(torch.zeros(4, 6), n, generator=seeded()) - target).abs().max().item() for n in (100, 400)}
    assert err[400] < 1e-2 and 3.5 < err[100] / err[400] < 4.5, err  # Euler: first order in 1 / steps


# -- DDPM math


@pytest.mark.parametrize("K", [100, 37])
def test_ddpm_cosine_schedule(K: int) -> None:
    abar, s = DDPM(**SMALL, steps=K).alpha_bar.double(), 0.008
    f = [math.cos((k / K + s) / (1 + s) * math.pi / 2) ** 2 for k in range(K + 1)]
    betas = [min(1 - f[k + 1] / f[k], 0.999) for k in range(K)]
    assert betas[-1] == 0.999 and all(b < 0.999 for b in betas[:-1])  # only the last is clipped
    expected = torch.tensor([f[k + 1] / f[0] for k in range(K - 1)] + [f[K - 1] / f[0] * 0.001]).double()
    assert torch.allclose(abar, expected, rtol=1e-5, atol=1e-12)
    assert (abar[1:] < abar[:-1]).all() and abar[0] < 1 and abar[-1] > 0


def test_ddpm_forward_marginal_and_loss() -> None:
    model, seen = DDPM(**{**SMALL, "horizon": 8}), []
    model.epsilon = lambda x, k, cond: seen.append((x, k)) or torch.zeros_like(x)
    mu = torch.full((8, 2), 2.0)
    loss = model.loss(mu.expand(4000, 8, 2), torch.zeros(4000, 6))
    xk, k = seen[0]
    ab = model.alpha_bar[k][:, None, None]
    assert k.min() == 0 and k.max() == 99 and len(k.unique()) > 90
    for rows in (k < 30, k >= 70):  # early (mean ~ mu) and late (mean ~ 0) steps
        z = (xk[rows] - ab[rows].sqrt() * mu) / (1 - ab[rows]).sqrt()
        assert abs(z.mean().item()) < 0.05 and abs(z.var().item() - 1) < 0.05
    assert abs(loss.item() - 1) < 0.05  # E|eps|^2 with a zero predictor


def test_ddpm_loss_is_the_mse_on_eps_of_the_same_draws() -> None:
    model, x1, cond = DDPM(**SMALL), torch.randn(4, 16, 2), torch.randn(4, 6)
    torch.manual_seed(3)
    loss = model.loss(x1, cond)
    torch.manual_seed(3)
    eps, k = torch.randn_like(x1), torch.randint(0, 100, (4,))
    ab = model.alpha_bar[k][:, None, None]
    pred = model.net(ab.sqrt() * x1 + (1 - ab).sqrt() * eps, k / 100, cond)
    assert torch.allclose(loss, (pred - eps).square().mean())


@pytest.mark.parametrize("steps", [None, 10, 2, 1])
def test_ddpm_perfect_predictor_returns_the_point_mass(steps: int | None) -> None:
    model, mu = DDPM(**SMALL), 2 * torch.rand(16, 2) - 1

    def epsilon(x: torch.Tensor, k: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        ab = model.alpha_bar[k][:, None, None]
        return (x - ab.sqrt() * mu) / (1 - ab).sqrt()

    model.epsilon = epsilon
    x = model.sample(torch.zeros(5, 6), steps=steps, generator=seeded())
    assert torch.allclose(x, mu.expand(5, 16, 2), atol=1e-3)


def point_mass_epsilon(model: DDPM, mu: torch.Tensor, seen: list):
    """The exact eps predictor for data = mu, recording each (x_k, k) it is asked about."""

    def epsilon(x: torch.Tensor, k: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        seen.append((x, k))
        ab = model.alpha_bar[k][:, None, None]
        return (x - ab.sqrt() * mu) / (1 - ab).sqrt()

    return epsilon


@pytest.mark.parametrize("steps", [None, 10])
def test_ddpm_reverse_steps_keep_the_forward_marginals(steps: int | None) -> None:
    """With the exact x0, a posterior step maps q(x_k | x0) to q(x_k' | x0): every intermediate
    sample is N(sqrt(abar_k) mu, 1 - abar_k)."""
    model, mu, seen = DDPM(**SMALL), torch.full((16, 2), 1.5), []
    model.epsilon = point_mass_epsilon(model, mu, seen)
    model.sample(torch.zeros(1000, 6), steps=steps, generator=seeded())
    assert len(seen) == (steps or 100)
    for x, k in seen[1:]:
        ab = model.alpha_bar[k[0]]
        z = (x - ab.sqrt() * mu) / (1 - ab).sqrt()
        assert abs(z.mean().item()) < 0.03 and abs(z.var().item() - 1) < 0.03, k[0].item()


def test_ddpm_guide_is_scaled_by_the_posterior_variance() -> None:
    model, mu, plain, guided = DDPM(**SMALL), torch.zeros(16, 2), [], []
    model.epsilon = point_mass_epsilon(model, mu, plain)
    model.sample(torch.zeros(3, 6), steps=2, generator=seeded())
    model.epsilon = point_mass_epsilon(model, mu, guided)
    model.sample(torch.zeros(3, 6), steps=2, guide=lambda x, t: torch.full_like(x, 2.0), generator=seeded())
    ab, ab_prev = model.alpha_bar[99].item(), model.alpha_bar[0].item()
    beta_tilde = (1 - ab_prev) / (1 - ab) * (1 - ab / ab_prev)  # first of the two steps, 99 -> 0
    assert torch.allclose(guided[1][0] - plain[1][0], torch.full((3, 16, 2), 2.0 * beta_tilde), atol=1e-6)


def test_ddpm_clips_the_predicted_x0() -> None:
    model = DDPM(**SMALL, clip=1.5)
    model.epsilon = lambda x, k, cond: -10 * x  # predicts a huge x0
    x = model.sample(torch.zeros(5, 6), steps=10, generator=seeded())
    assert x.abs().max() <= 1.5 + 1e-5 and x.abs().max() > 1.4


def test_ddpm_strided_timesteps() -> None:
    model = DDPM(**SMALL)
    assert model.timesteps(1) == [99] and model.timesteps(2) == [99, 0]
    assert model.timesteps(100) == list(range(99, -1, -1))
    assert len(set(model.timesteps(37))) == 37
    with pytest.raises(ValueError, match="1 .. 100 steps, got 101"):
        model.sample(torch.zeros(1, 6), steps=101)
