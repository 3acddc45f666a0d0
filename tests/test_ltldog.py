"""LTLDoG: a training step of a real Planner reaches the score predictor; labels are the exact
clipped robustness of the env's positions of the rows' states; the guide is exact at scale 0
and raises the score otherwise; the score predictor learns robustness; the config composes and
builds (any encoder as the score encoder, old runs' GCN state-dict keys); backbones import no
encoder; a tiny run fits and evaluates on Panda (3-D positions) end to end."""

from __future__ import annotations

import importlib.util
import inspect
import json

import pytest
import torch

import backbones
import encoders
import envs
from ablate.config import compose, group_kwargs
from ablate.config_rules import ENCODER_NAMES
from ablate.data.module import Normalizer
from ablate.fit import build_planner
from ablate.planner import Planner
from ablate.stl import parse, robustness
from backbones.ltldog import LTLDoG
from encoders.gcn import GCNEncoder

STATS = {"states": {"mean": [0.5, -0.5], "std": [2.0, 1.5]},  # like a dataset manifest's "stats"
         "controls": {"mean": [0.0, 0.1], "std": [0.5, 0.6]}}
FORMULAS = [
    "!circle(0, 0, 1) U[0,30] circle(2, 2, 0.5) & G[0,63] !circle(-2, 0, 1)",
    "F[0,20] G[0,5] circle(1, 1, 0.6) | F[30,60] circle(-3, 3, 0.5)",
    "F[2,30] (circle(3, -3, 0.5) & F[0,10] circle(-3, -3, 0.5))",
]
TINY = {"channels": 4, "horizon": 64, "dim": 8, "score_hidden": 16}  # linear env: 2 controls + 2 states
LINEAR = envs.make("linear")
HAVE_PANDA = all(importlib.util.find_spec(m) for m in ("pybullet", "pybullet_data", "pytorch_kinematics"))
needs_panda = pytest.mark.skipif(not HAVE_PANDA, reason='needs pip install -e ".[panda]"')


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


def tiny_planner(positions=LINEAR.positions, **backbone_kwargs) -> Planner:
    """A real Planner: goal encoder (width 8) + LTLDoG at tiny widths with a 3-layer GCN score
    encoder (as build_planner makes them), linear env dimensions and positions."""
    kwargs = {**TINY, **backbone_kwargs}
    encoder = encoders.make("goal", hidden=8, out_dim=8, layers=1)
    width = kwargs["score_hidden"]
    scorer = encoders.make("gcn", hidden=width, out_dim=width, layers=3)
    backbone = backbones.make("ltldog", cond_dim=8 + 8, score_encoder=scorer, positions=positions, **kwargs)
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
    assert len(planner.backbone._features) == 3
    assert not any("_parsed" in k or "_features" in k for k in planner.state_dict())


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


def test_the_labels_score_the_positions_they_are_handed() -> None:
    """The predicates read ``positions(states)`` (the env's, handed in by build_planner), not
    ``states[..., :2]``: a stand-in positions function is called with the world-unit states
    1..T and its output is what the labels score."""
    seen = []

    def positions(states: torch.Tensor) -> torch.Tensor:
        seen.append(states)
        return 0.5 * states.flip(-1) + 1.0  # not the first two coordinates

    planner = tiny_planner(positions=positions)
    rows, formulas = torch.randn(3, 64, 4), [parse(t) for t in FORMULAS]
    got = planner.backbone.labels(rows, formulas, planner)
    states = rows[..., 2:] * torch.tensor(STATS["states"]["std"]) + torch.tensor(STATS["states"]["mean"])
    assert len(seen) == 1 and torch.allclose(seen[0], states)
    want = torch.stack([robustness(f, positions(states[i : i + 1]))[0].clamp(-1, 1) for i, f in enumerate(formulas)])
    assert torch.allclose(got, want, atol=1e-6)
    assert not torch.allclose(got, exact_labels(planner, rows, FORMULAS, 1.0))  # states[..., :2] would differ
    seen.clear()
    planner.backbone.auxiliary_loss(rows, FORMULAS, planner)  # training reads them too
    assert len(seen) == 1 and seen[0].shape == (6, 64, 2)


def test_without_a_score_encoder_or_positions_the_score_predictor_says_so() -> None:
    model = backbones.make("ltldog", **TINY)  # e.g. tests/test_backbones.py: loss and sample only
    with pytest.raises(ValueError, match="ltldog: no score_encoder"):
        model.embed([parse(FORMULAS[0])])
    planner = tiny_planner(positions=None)
    with pytest.raises(ValueError, match="ltldog: no positions"):
        planner.backbone.labels(torch.randn(1, 64, 4), [parse(FORMULAS[0])], planner)
    with pytest.raises(ValueError, match=r"out_dim \(8\) must be score_hidden \(16\)"):
        backbones.make("ltldog", **TINY, score_encoder=encoders.make("gcn", hidden=8, out_dim=8))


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


@pytest.mark.heavy(9)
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
    assert (model.channels, model.horizon, model.score_encoder.out_dim) == (4, 64, 16)
    assert isinstance(model.score_encoder, GCNEncoder) and len(model.score_encoder.convs) == 3
    assert model.positions == env.positions  # the env's, handed in
    # every config key is a constructor argument with the same default, and vice versa, but
    # score_encoder (a name here, the encoder built from it there) and score_layers (its layers)
    keys = group_kwargs(compose(["backbone=ltldog"]).backbone)
    params = inspect.signature(LTLDoG).parameters
    passed = {"channels", "horizon", "cond_dim", "dim", "net", "positions", "attention"}  # the env, the encoder, model.*
    assert set(keys) - {"score_layers"} == set(params) - passed
    built = {"score_encoder", "score_layers"}
    assert all(keys[k] == params[k].default for k in keys if k not in built), keys
    assert (keys["score_encoder"], keys["score_layers"]) == ("gcn", 3)


TINY_LTLDOG = ["encoder=goal", "backbone=ltldog", "encoder.hidden=8", "encoder.out_dim=8", "model.dim=8",
               "model.x0_dim=8", "backbone.score_hidden=8", "backbone.score_layers=2"]


@pytest.mark.parametrize("name", ENCODER_NAMES)
def test_any_encoder_is_a_score_encoder_with_its_own_features(name: str) -> None:
    """``backbone.score_encoder`` picks the score encoder (width score_hidden, score_layers
    layers where it takes layers); formulas reach it through its own featurize and collate."""
    planner, _ = build_planner(compose([*TINY_LTLDOG, f"backbone.score_encoder={name}"]), STATS)
    model = planner.backbone
    scorer = model.score_encoder
    assert type(scorer) is encoders.ENCODERS[name] and scorer.out_dim == 8
    takes_layers = "layers" in inspect.signature(type(scorer)).parameters
    like = encoders.make(name, hidden=8, out_dim=8, **({"layers": 2} if takes_layers else {}))
    assert {k: v.shape for k, v in scorer.state_dict().items()} == {k: v.shape for k, v in like.state_dict().items()}
    loss = model.auxiliary_loss(torch.randn(3, 64, 4), FORMULAS, planner)
    loss.backward()
    assert torch.isfinite(loss) and all(p.grad is not None for p in scorer.parameters() if p.requires_grad)
    feature = model._features[str(parse(FORMULAS[0]))]
    want = type(scorer).featurize(parse(FORMULAS[0]))
    assert type(feature) is type(want)


def test_an_unknown_score_encoder_is_refused_before_any_work() -> None:
    from ablate.config_rules import ConfigValueError

    with pytest.raises(ConfigValueError, match="backbone.score_encoder=nope: must be one of gat, gcn, gin, goal"):
        compose([*TINY_LTLDOG, "backbone.score_encoder=nope"])


def test_the_default_score_encoder_keeps_the_old_state_dict_keys() -> None:
    """ltldog runs made before ``backbone.score_encoder`` (a config.yaml without the key, a GCN
    built inside the backbone) load: the key defaults to gcn and the GCN's weights keep their
    names ``backbone.scorer.gnn.*``."""
    from omegaconf import open_dict

    cfg = compose(TINY_LTLDOG)
    keys = set(build_planner(cfg, STATS)[0].state_dict())
    gcn = {f"backbone.scorer.gnn.{k}" for k in GCNEncoder(hidden=8, out_dim=8, layers=2).state_dict()}
    assert gcn == {k for k in keys if k.startswith("backbone.scorer.gnn.")}
    assert {"backbone.scorer.gnn.convs.1.lin.weight", "backbone.scorer.gnn.readout.weight"} <= keys
    with open_dict(cfg):
        del cfg.backbone.score_encoder  # an old run's config.yaml
    old = build_planner(cfg, STATS)[0]
    assert isinstance(old.backbone.score_encoder, GCNEncoder) and set(old.state_dict()) == keys


def test_backbones_import_no_encoder() -> None:
    """House rule (#21): the planner's factory composes encoders and backbones; backbones get
    their score encoder handed in."""
    from test_encoders import imported_modules

    for name, modules in imported_modules("backbones").items():
        assert not any(m.split(".")[0] == "encoders" for m in modules), f"backbones/{name}: {sorted(modules)}"


STEPS = 400


@pytest.mark.heavy(14)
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


# -- Panda end to end (3-D positions: the end effector)


@needs_panda
def test_build_planner_hands_ltldog_the_panda_positions() -> None:
    """On Panda the labels score the end effector's xyz (env.positions), which the 3-D cubes and
    spheres need; ``states[..., :2]`` (two joint angles) could not score them."""
    stats = {"states": {"mean": [0.0] * 7, "std": [1.0] * 7}, "controls": {"mean": [0.0] * 7, "std": [1.0] * 7}}
    planner, env = build_planner(compose(["env=panda", *TINY_LTLDOG]), stats)
    model = planner.backbone
    assert model.positions == env.positions
    formula = parse("F[0,63] cube(5, 2, 7, 0.8) & G[0,63] !sphere(4, -3, 8, 0.8)")
    rows = 0.1 * torch.randn(2, 64, 14)
    got = model.labels(rows, [formula, formula], planner)
    states = rows[..., 7:].double()
    want = robustness(formula, env.positions(states)).clamp(-1, 1)
    assert torch.allclose(got.double(), want, atol=1e-5)


@needs_panda
def test_a_tiny_ltldog_fits_and_evaluates_on_panda(panda_data, tmp_path, capsys) -> None:
    from ablate.cli import main
    from ablate.fit import load_run

    run_dir = tmp_path / "run"
    args = ["fit", "env=panda", "backbone=ltldog", "encoder=goal", f"data.path={panda_data}", f"run.dir={run_dir}",
            "trainer.max_epochs=1", "trainer.batch_size=8", "trainer.log_every_n_steps=1", "logger.wandb=disabled",
            "eval.n_specs=1", "eval.samples=2", "eval.ode_steps=2", "encoder.hidden=16", "encoder.out_dim=16",
            "model.dim=8", "model.x0_dim=8", "backbone.score_hidden=8", "backbone.score_layers=1",
            "backbone.guide_steps=2", "backbone.guide_iters=1"]  # eval samples guided by the score predictor
    assert main(args) == 0
    assert "val: satisfaction" in capsys.readouterr().out
    results = json.loads((run_dir / "results.json").read_text())
    assert set(results["metrics"]) == {"train", "val"}
    for m in results["metrics"].values():
        assert m["n_specs"] == 1 and 0 <= m["satisfaction"] <= 1 and m["seconds_median"] > 0
    logged = (run_dir / "logs" / "metrics.csv").read_text().splitlines()
    header, rows = logged[0].split(","), [line.split(",") for line in logged[1:]]
    for key in ("train/auxiliary_loss", "val/auxiliary_loss"):
        values = [float(r[header.index(key)]) for r in rows if r[header.index(key)]]
        assert values and all(torch.isfinite(torch.tensor(values))), key
    _, planner, env = load_run(run_dir)  # and the run loads, its score predictor on the arm
    assert planner.backbone.positions == env.positions and env.name == "panda"
