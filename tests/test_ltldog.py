"""LTLDoG: a training step of a real Planner reaches the score predictor; labels are the exact
clipped robustness of the rows' states; the guide is exact at scale 0 and raises the score
otherwise; the score predictor learns robustness; the config composes and builds."""

from __future__ import annotations

import inspect

import pytest
import torch

import backbones
import encoders
import envs
from ablate.config import compose, group_kwargs
from ablate.data.module import Normalizer
from ablate.fit import build_planner
from ablate.planner import Planner
from ablate.stl import parse, robustness
from backbones.ltldog import LTLDoG

STATS = {"states": {"mean": [0.5, -0.5], "std": [2.0, 1.5]},  # like a dataset manifest's "stats"
         "controls": {"mean": [0.0, 0.1], "std": [0.5, 0.6]}}
FORMULAS = [
    "!circle(0, 0, 1) U[0,30] circle(2, 2, 0.5) & G[0,63] !circle(-2, 0, 1)",
    "F[0,20] G[0,5] circle(1, 1, 0.6) | F[30,60] circle(-3, 3, 0.5)",
    "F[2,30] (circle(3, -3, 0.5) & F[0,10] circle(-3, -3, 0.5))",
]
TINY = {"channels": 4, "horizon": 64, "dim": 8, "score_hidden": 16}  # linear env: 2 controls + 2 states


@pytest.fixture(autouse=True)
def _seed_and_one_thread():
    """Seeded; one intra-op thread (much faster than two on a loaded 2-core machine)."""
    threads = torch.get_num_threads()
    torch.manual_seed(0)
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def seeded(seed: int = 1) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def tiny_planner(**backbone_kwargs) -> Planner:
    """A real Planner: goal encoder (width 8) + LTLDoG at tiny widths, linear env dimensions."""
    encoder = encoders.make("goal", hidden=8, out_dim=8, layers=1)
    backbone = backbones.make("ltldog", cond_dim=8 + 8, **{**TINY, **backbone_kwargs})
    return Planner(encoder, backbone, Normalizer(STATS), state_dim=2, control_dim=2, x0_dim=8)


def batch_of(planner: Planner, texts: list[str]) -> dict:
    """A training batch like STLDataModule.collate's: standardised controls and states."""
    enc, B = planner.encoder, len(texts)
    batch = {"cond": enc.collate([enc.featurize(parse(t)) for t in texts]), "formula": list(texts),
             "controls": torch.randn(B, 64, 2), "states": torch.randn(B, 65, 2)}
    batch["x0"] = batch["states"][:, 0]
    return batch


def exact_labels(planner: Planner, rows: torch.Tensor, texts: list[str], clip: float) -> torch.Tensor:
    """Independently, row by row: robustness of the world-unit states 1..T, clipped -> (B,)."""
    states = rows[..., 2:] * torch.tensor(STATS["states"]["std"]) + torch.tensor(STATS["states"]["mean"])
    return torch.stack([robustness(parse(t), states[i : i + 1])[0].clamp(-clip, clip)
                        for i, t in enumerate(texts)])


# -- training


def test_a_planner_training_step_trains_the_score_predictor() -> None:
    planner = tiny_planner()
    assert isinstance(planner.backbone, LTLDoG)
    logged = {}
    planner.log = lambda name, value, **kwargs: logged.__setitem__(name, value)  # no Trainer here
    loss = planner.training_step(batch_of(planner, FORMULAS), 0)
    aux, generative = logged["train/auxiliary_loss"], logged["train/generative_loss"]
    assert torch.isfinite(aux) and aux > 0 and torch.isfinite(generative)
    assert torch.allclose(loss, generative + aux)
    loss.backward()
    scorer = dict(planner.backbone.scorer.named_parameters())
    for name, p in scorer.items():
        assert p.grad is not None and torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0, name
    assert all(p.grad is not None for p in planner.backbone.net.parameters())  # the flow still trains
    before = {k: p.detach().clone() for k, p in scorer.items()}
    torch.optim.Adam(planner.parameters(), lr=1e-3).step()
    assert all(not torch.equal(before[k], p) for k, p in scorer.items())
    assert set(planner.backbone._parsed) == set(FORMULAS)  # parsed once per string, cached
    assert len(planner.backbone._graphs) == 3
    assert not any("_parsed" in k or "_graphs" in k for k in planner.state_dict())


@pytest.mark.parametrize("clip", [1.0, 0.3])
def test_labels_are_the_exact_clipped_robustness_of_the_row_states(clip: float) -> None:
    planner = tiny_planner(score_clip=clip)
    model, rows = planner.backbone, torch.randn(3, 64, 4)
    got = model.labels(rows, [parse(t) for t in FORMULAS], planner)
    want = exact_labels(planner, rows, FORMULAS, clip)
    assert torch.allclose(got, want, atol=1e-6)
    assert got.abs().max() <= clip
    if clip < 1:
        assert (got.abs() == clip).any()  # the clip is exercised


def test_the_auxiliary_loss_is_the_weighted_mse_on_demonstrations_and_noised_copies() -> None:
    planner = tiny_planner(noise_max=0.8, score_weight=2.5)
    model, rows = planner.backbone, torch.randn(3, 64, 4)
    torch.manual_seed(7)
    loss = model.auxiliary_loss(rows, FORMULAS, planner)
    torch.manual_seed(7)  # the same draws, in the documented order
    sigma = 0.8 * torch.rand(3)
    noised = rows + sigma[:, None, None] * torch.randn_like(rows)
    both, texts = torch.cat([rows, noised]), FORMULAS + FORMULAS
    want = exact_labels(planner, both, texts, 1.0)
    pred = model.score([parse(t) for t in texts], both)
    assert torch.allclose(loss, 2.5 * (pred - want).square().mean(), atol=1e-6)


# -- sampling


def test_guide_at_scale_zero_is_exact_and_otherwise_raises_the_score() -> None:
    env = envs.make("linear")
    planner = tiny_planner(score_margin=10.0)  # the cost is active for every sample
    planner.eval()
    model, formula, x0 = planner.backbone, parse(FORMULAS[1]), torch.tensor([1.0, -1.0])
    one = planner.encoder.collate([planner.encoder.featurize(formula)])
    plain = planner.sample(one, x0, samples=4, steps=4, generator=seeded())
    model.guide_scale = 0.0
    zero = planner.sample(one, x0, samples=4, steps=4, generator=seeded(), formula=formula, env=env)
    assert torch.equal(plain[0], zero[0]) and torch.equal(plain[1], zero[1])
    model.guide_scale = 1.0
    guided = planner.sample(one, x0, samples=4, steps=4, generator=seeded(), formula=formula, env=env)
    assert (guided[0] - plain[0]).abs().max() > 1e-4
    with torch.no_grad():  # the same, as rows: the guide moves them up the predicted score
        cond = planner.condition(one, planner.normalizer.encode("states", x0)[None]).expand(4, -1)
        rows_plain = model.sample(cond, steps=4, generator=seeded())
        rows_guided = model.sample(cond, steps=4, guide=model.guide(formula, env, x0, planner, 4),
                                   generator=seeded())
        assert model.score([formula], rows_guided).mean() > model.score([formula], rows_plain).mean()


# -- learning


def smooth_rows(planner: Planner, n: int, generator: torch.Generator) -> torch.Tensor:
    """Random smooth paths in [-3, 3]^2 (a line plus a sine bump) as standardised rows (n, 64, 4)."""
    a, b = (6 * torch.rand(n, 1, 2, generator=generator) - 3 for _ in range(2))
    s = torch.linspace(0, 1, 65)[None, :, None]
    states = a + (b - a) * s + torch.sin(torch.pi * s) * (2 * torch.rand(n, 1, 2, generator=generator) - 1)
    controls = (states[:, 1:] - states[:, :-1]) / 0.5
    norm = planner.normalizer
    return torch.cat([norm.encode("controls", controls), norm.encode("states", states[:, 1:])], dim=-1)


def test_the_score_predictor_learns_robustness() -> None:
    """Trained alone (its own auxiliary loss, Adam, 400 steps of 32 rows + their noised copies)
    on 384 smooth paths under 3 formulas; on 192 held-out noised paths the Pearson correlation
    of score and exact clipped robustness is >= 0.7 overall (0.81 at seed 0, 0.80 - 0.85 at
    seeds 1-3 when written) and >= 0.5 within each formula (0.65 - 0.88), so the score reads
    the path, not only the formula."""
    texts = ["F[0,63] circle(1, 1, 0.5)", "G[0,63] !circle(0, 0, 1)", "F[0,63] circle(-2, 2, 0.5)"]
    planner = tiny_planner(score_hidden=32, noise_max=1.0)
    model = planner.backbone
    rows, labels_of = smooth_rows(planner, 384, seeded(0)), [texts[i % 3] for i in range(384)]
    optimizer = torch.optim.Adam(model.scorer.parameters(), lr=3e-3)
    for _ in range(400):
        pick = torch.randint(0, 384, (32,)).tolist()
        loss = model.auxiliary_loss(rows[pick], [labels_of[i] for i in pick], planner)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    g = seeded(1)
    test = smooth_rows(planner, 192, g)
    test = test + torch.rand(192, 1, 1, generator=g) * torch.randn(test.shape, generator=g)
    test_texts = [texts[i % 3] for i in range(192)]
    with torch.no_grad():
        pred = model.score([parse(t) for t in test_texts], test)
    want = exact_labels(planner, test, test_texts, 1.0)
    assert want.std() > 0.3  # the labels vary
    corr = torch.corrcoef(torch.stack([pred, want]))[0, 1]
    assert corr >= 0.7, f"Pearson correlation {corr:.3f} < 0.7"
    for k in range(3):
        part = torch.corrcoef(torch.stack([pred[k::3], want[k::3]]))[0, 1]
        assert part >= 0.5, f"{texts[k]}: Pearson correlation {part:.3f} < 0.5"


# -- config


def test_the_config_composes_and_builds() -> None:
    cfg = compose(["encoder=goal", "backbone=ltldog", "encoder.hidden=16", "encoder.out_dim=16",
                   "model.dim=8", "model.x0_dim=8", "backbone.score_hidden=16"])
    planner, env = build_planner(cfg, STATS)
    model = planner.backbone
    assert isinstance(model, LTLDoG) and env.name == "linear"
    assert (model.channels, model.horizon, model.scorer.gnn.out_dim) == (4, 64, 16)
    # every config key is a constructor argument with the same default, and vice versa
    keys = group_kwargs(compose(["backbone=ltldog"]).backbone)
    params = inspect.signature(LTLDoG).parameters
    passed = {"channels", "horizon", "cond_dim", "dim", "net"}  # from the env, the encoder and model.*
    assert set(keys) == set(params) - passed
    assert all(keys[k] == params[k].default for k in keys), keys


STEPS = 400


def test_the_score_predictor_ranks_held_out_noised_demonstrations(tiny_data) -> None:
    """Trained (its auxiliary loss alone, 400 Adam steps, 4 noised copies per demonstration per
    step) on the first demonstration of each train specification of a tiny dataset; on noised
    copies of the held-out second demonstrations its score correlates with their exact clipped
    robustness: Pearson >= 0.6 (stated threshold; 0.71 - 0.76 over three seeds when written). Unseen formulas are harder: with this dataset's
    8 training formulas the correlation on the val split's formulas was 0.22, so it is not
    asserted."""
    from ablate.data.module import STLDataModule

    module = STLDataModule(tiny_data, batch_size=64, featurize=lambda f: None, collate=lambda items: items)
    module.setup()
    planner = tiny_planner(score_hidden=32, noise_max=1.0)
    planner.normalizer = module.normalizer
    model = planner.backbone
    data = module.datasets["train"]
    first, second = {}, {}
    for i, spec in enumerate(data.spec.tolist()):
        (second if spec in first else first).setdefault(spec, i)
    held = [spec for spec in first if spec in second]
    assert len(held) >= 5

    def rows_of(index: dict) -> tuple[torch.Tensor, list[str]]:
        items = [data[index[spec]] for spec in held]
        rows = torch.stack([torch.cat([it["controls"], it["states"][1:]], -1) for it in items])
        return rows, [it["formula"] for it in items]

    train, train_texts = rows_of(first)
    optimizer = torch.optim.Adam(model.scorer.parameters(), lr=3e-3)
    for _ in range(STEPS):
        loss = model.auxiliary_loss(train.repeat(4, 1, 1), train_texts * 4, planner)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    rows, texts = rows_of(second)
    g = seeded(2)
    copies = 16
    sigma = torch.rand(copies * len(rows), 1, 1, generator=g)
    noised = rows.repeat(copies, 1, 1) + sigma * torch.randn((copies * len(rows), *rows.shape[1:]), generator=g)
    formulas = [parse(t) for t in texts] * copies
    with torch.no_grad():
        pred = model.score(formulas, noised)
    want = model.labels(noised, formulas, planner)
    assert want.std() > 0.1  # the labels vary
    corr = torch.corrcoef(torch.stack([pred, want]))[0, 1].item()
    print(f"held-out noised demonstrations: Pearson {corr:.3f}")
    assert corr >= 0.6, f"Pearson correlation {corr:.3f} < 0.6"
