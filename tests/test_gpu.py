"""The device settings: the ``gpu`` tests (CUDA against the CPU: STL robustness, the solver
and ``ablate data``, fit + eval + plan, bf16 sampling, the compiled training step), skipped
where torch sees no CUDA device, and the plumbing that any machine can check (what ``auto``
and ``cpu`` resolve to, ``cuda`` refused in one line naming the key where there is no CUDA).

On a GPU machine: ``python -m pytest -m gpu`` (``bench/gpu_check.sh`` runs it)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf, open_dict

import envs
from ablate.cli import main
from ablate.config import compose
from ablate.data.generate import DataConfig, run
from ablate.data.shards import load_dataset
from ablate.data.shards import MANIFEST, read_json, read_shard, shard_path
from ablate.solver import DeviceError, SolverConfig, resolve_device, solve
from ablate.stl import batch_robustness, parse, robustness
from ablate.stl.templates import TEMPLATES, SceneConfig, sample_template

SMALL = ["encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]
NO_CUDA = not torch.cuda.is_available()
no_cuda_only = pytest.mark.skipif(not NO_CUDA, reason="checks the refusal on a machine without CUDA")
gpu = pytest.mark.gpu


def template_formulas(n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    return [sample_template(TEMPLATES[i % 4], SceneConfig(), rng).formula for i in range(n)]


def easy_tasks(env, n: int):
    rngs = [np.random.default_rng([7, s]) for s in range(n)]
    return [env.sample_task("single", r) for r in rngs], [np.random.default_rng([7, s, 1]) for s in range(n)]


# ----------------------------------------------------------------------------- any machine


def test_auto_and_cpu_resolve_here_and_unknown_names_are_refused() -> None:
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cpu" if NO_CUDA else "cuda")
    with pytest.raises(DeviceError, match=r"^eval.device=gpu: must be one of auto, cpu, cuda$"):
        resolve_device("gpu", "eval.device")


@no_cuda_only
def test_cuda_without_cuda_is_refused_in_one_line_naming_the_key(tmp_path, capsys) -> None:
    with pytest.raises(DeviceError, match=r"^device=cuda: CUDA is not available on this machine .*; "
                                          r"use device=cpu or device=auto$"):
        resolve_device("cuda")
    # ablate data: refused before any work, nothing written
    assert main(["data", "device=cuda", f"out={tmp_path / 'data'}", "n_specs=2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "device=cuda" in err and "CUDA is not available" in err
    assert not (tmp_path / "data").exists()
    # ablate fit: the compose-time rule names eval.device
    with pytest.raises(ValueError, match=r"^eval.device=cuda: must be auto or cpu, or cuda where torch sees"):
        compose(["eval.device=cuda"])
    assert main(["fit", "eval.device=cuda", f"run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "eval.device=cuda" in err and not (tmp_path / "run").exists()
    # ablate eval of a classical method, and ablate plan (before the run folder is read)
    assert main(["eval", "method=grad", "device=cuda", f"run.dir={tmp_path / 'grad'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "eval.device=cuda" in err and not (tmp_path / "grad").exists()
    assert main(["plan", "F[0,10] circle(1, 1, 0.5)", f"run={tmp_path / 'none'}", "x0=[0,0]", "device=cuda"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "device=cuda: CUDA is not available" in err


def test_the_run_device_follows_eval_device_then_the_accelerator() -> None:
    from ablate.fit import _device

    assert _device(compose(["eval.device=cpu"])) == torch.device("cpu")
    assert _device(compose(["trainer.accelerator=cpu"])) == torch.device("cpu")  # auto: as trained
    assert _device(compose([])) == resolve_device("auto")
    old = compose([])
    with open_dict(old):
        del old.eval["device"]  # a config.yaml written before the key existed
    assert _device(old) == resolve_device("auto")
    with pytest.raises(ValueError, match="eval.device=gpu: must be"):
        compose(["eval.device=gpu"])


def test_a_classical_method_evaluates_on_the_named_device(tiny_data, tmp_path) -> None:
    folder = tmp_path / "grad_lite"
    assert main(["eval", "method=grad_lite", "device=cpu", f"data.path={tiny_data}", "split=val", "n_specs=1",
                 "iterations=2", "inits=4", f"run.dir={folder}"]) == 0
    result = json.loads(next(folder.glob("results-*.json")).read_text())
    assert result["eval"]["device"] == "cpu" and result["metrics"]["val"]["n_specs"] == 1
    assert OmegaConf.load(folder / "config.yaml").eval.device == "cpu"


# ----------------------------------------------------------------------------- CUDA


@gpu
@pytest.mark.parametrize("tau", [None, 20.0])
def test_stl_robustness_on_cuda_equals_the_cpu(tau) -> None:
    formulas = template_formulas(32)
    pos = torch.rand(32, 64, 65, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(0)) * 10 - 5
    cpu = batch_robustness(formulas, pos, tau=tau)
    cuda = batch_robustness(formulas, pos.cuda(), tau=tau)
    assert cuda.device.type == "cuda" and cuda.dtype == torch.float64
    torch.testing.assert_close(cuda.cpu(), cpu, rtol=1e-12, atol=1e-12)
    # one formula on a shared batch, with its gradient (smooth) or its value at every step
    formula = parse("G[0,63] !circle(0.5,0.5,0.2) & F[10,40] (circle(0.2,0.8,0.15) & F[0,10] G[0,5] circle(0.8,0.2,0.15))")
    leaf_cpu, leaf_cuda = pos[0].clone().requires_grad_(), pos[0].cuda().requires_grad_()
    a, b = robustness(formula, leaf_cpu, tau=tau), robustness(formula, leaf_cuda, tau=tau)
    torch.testing.assert_close(b.detach().cpu(), a.detach(), rtol=1e-12, atol=1e-12)
    if tau is not None:
        a.sum().backward()
        b.sum().backward()
        torch.testing.assert_close(leaf_cuda.grad.cpu(), leaf_cpu.grad, rtol=1e-10, atol=1e-12)


@gpu
def test_the_solver_on_cuda_solves_tiny_tasks_as_well_as_on_the_cpu() -> None:
    env = envs.make("linear")
    tasks, rngs = easy_tasks(env, 12)
    config = SolverConfig(starts=2, inits=4, iterations=100, stop_starts=1, check_every=10)
    cuda = solve(env, tasks, rngs, config, device="cuda")
    assert {x.device.type for x in (cuda.x0, cuda.controls, cuda.states, cuda.robustness)} == {"cuda"}
    tasks, rngs = easy_tasks(env, 12)
    cpu = solve(env, tasks, rngs, config)
    solved_cuda = (cuda.robustness > 0).any(1).float().mean().item()
    solved_cpu = (cpu.robustness > 0).any(1).float().mean().item()
    assert solved_cuda >= 0.9 and solved_cuda >= solved_cpu - 1 / 12
    torch.testing.assert_close(cuda.x0.cpu(), cpu.x0, rtol=0, atol=0)  # the same draws, on the CPU
    # the reported robustness is the exact score of the stored rollout, recomputed on the CPU
    states = env.rollout(cuda.x0.cpu().flatten(0, 1), cuda.controls.cpu().flatten(0, 1)).view_as(cuda.states)
    torch.testing.assert_close(states, cuda.states.cpu(), rtol=1e-12, atol=1e-12)
    rho = batch_robustness([t.formula for t in tasks], env.positions(states))
    torch.testing.assert_close(rho, cuda.robustness.cpu(), rtol=1e-9, atol=1e-9)


@gpu
def test_ablate_data_on_cuda_records_the_device_and_keeps_the_specifications(tmp_path) -> None:
    settings = dict(env="linear", n_specs=8, shard_size=4, workers=1, solver=SolverConfig(starts=2, inits=2, iterations=40))
    gpu_root = run(DataConfig(**settings, device="cuda", out=str(tmp_path / "cuda")), progress=False)
    cpu_root = run(DataConfig(**settings, device="cpu", out=str(tmp_path / "cpu")), progress=False)
    gpu_manifest, gpu_specs, gpu_demos = load_dataset(gpu_root)
    cpu_manifest, cpu_specs, cpu_demos = load_dataset(cpu_root)
    assert gpu_manifest["settings"] == cpu_manifest["settings"]  # the device is no content setting
    assert gpu_manifest["devices"] == {"cuda": 2} and cpu_manifest["devices"] == {"cpu": 2}
    assert read_shard(shard_path(gpu_root, 0)).attrs["device"] == "cuda"
    assert "device" not in read_shard(shard_path(cpu_root, 0)).attrs
    for key in ("spec_index", "formula", "template", "split"):  # sampled on the CPU: identical
        np.testing.assert_array_equal(gpu_specs[key], cpu_specs[key])
    assert gpu_specs["n_demos"].sum() >= cpu_specs["n_demos"].sum() - 3  # as good (other rounding, other paths)
    env = envs.make("linear")
    states = env.rollout(torch.from_numpy(gpu_demos["x0"].astype(np.float64)),
                         torch.from_numpy(gpu_demos["controls"].astype(np.float64)))
    np.testing.assert_allclose(states.numpy(), gpu_demos["states"], rtol=2.0**-23, atol=1e-6)
    formula_of = dict(zip(gpu_specs["spec_index"].tolist(), gpu_specs["formula"]))
    for j, s in enumerate(gpu_demos["spec_index"].tolist()):
        rho = robustness(parse(formula_of[s]), env.positions(states[j:j + 1])).item()
        assert rho > 0 and rho == pytest.approx(gpu_demos["robustness"][j], abs=1e-9)


@pytest.fixture(scope="module")
def cuda_run(tiny_data, tmp_path_factory):
    """A tiny run trained on the GPU (trainer.accelerator=gpu) and evaluated there."""
    folder = tmp_path_factory.mktemp("cuda") / "run"
    assert main(["fit", f"data.path={tiny_data}", f"run.dir={folder}", "trainer.accelerator=gpu",
                 "trainer.max_epochs=1", "logger.wandb=disabled", "eval.n_specs=2", "eval.samples=8",
                 "eval.ode_steps=2", "trainer.batch_size=8", *SMALL]) == 0
    return folder


@gpu
def test_fit_eval_and_plan_on_cuda(cuda_run, tiny_data, tmp_path, capsys) -> None:
    from ablate.fit import load_run

    results = json.loads((cuda_run / "results.json").read_text())
    assert {"train", "val"} <= set(results["metrics"]) and results["eval"]["device"] == "auto"
    _, planner, _ = load_run(cuda_run)
    assert planner.device.type == "cuda"
    assert main(["eval", f"run={cuda_run}", "split=val", "n_specs=1", "samples=4", "ode_steps=2"]) == 0
    assert main(["plan", "F[0,40] circle(2, 2, 0.6)", f"run={cuda_run}", "x0=[-3,-3]", "samples=8",
                 "ode_steps=2", "device=cuda", f"out={tmp_path / 'cuda.png'}"]) == 0
    assert main(["plan", "F[0,40] circle(2, 2, 0.6)", f"run={cuda_run}", "x0=[-3,-3]", "samples=8",
                 "ode_steps=2", "device=cpu", f"out={tmp_path / 'cpu.png'}"]) == 0
    assert (tmp_path / "cuda.png").exists() and (tmp_path / "cpu.png").exists()
    for name, settings in (("grad", ["iterations=3", "inits=4"]), ("cem", ["iterations=2", "population=8", "elites=2"])):
        folder = tmp_path / name
        assert main(["eval", f"method={name}", "device=cuda", f"data.path={tiny_data}", "split=val", "n_specs=2",
                     f"run.dir={folder}", *settings]) == 0
        assert json.loads(next(folder.glob("results-*.json")).read_text())["metrics"]["val"]["n_specs"] == 2
    capsys.readouterr()


@gpu
def test_bf16_autocast_sampling_on_cuda(tiny_data) -> None:
    from ablate.fit import build_planner
    from ablate.precision import sampling_dtype

    planner, env = build_planner(compose(SMALL), read_json(tiny_data / MANIFEST)["stats"])
    planner = planner.to("cuda").eval()
    seen = []
    layer = next(m for m in planner.backbone.net.modules() if isinstance(m, (torch.nn.Conv1d, torch.nn.Linear)))
    layer.register_forward_hook(lambda module, inputs, output: seen.append(output.dtype))
    enc = planner.encoder
    cond = enc.to_device(enc.collate([enc.featurize(parse("F[0,40] circle(2, 2, 0.6)"))]))
    x0 = torch.tensor([-3.0, -3.0], device="cuda")
    out = {}
    for dtype in (None, torch.bfloat16):
        seen.clear()
        generator = torch.Generator(device="cuda").manual_seed(0)
        out[dtype] = planner.sample(cond, x0, 64, 4, generator=generator, dtype=dtype)
        assert seen and set(seen) == {torch.float32 if dtype is None else torch.bfloat16}
        controls, states = out[dtype]
        assert controls.dtype == states.dtype == torch.float32 and controls.device.type == "cuda"
        assert torch.isfinite(controls).all() and torch.isfinite(states).all()
    torch.testing.assert_close(out[torch.bfloat16][0], out[None][0], rtol=0.1, atol=0.1)  # bf16: ~3 digits
    if torch.cuda.is_bf16_supported():
        assert sampling_dtype("auto", "cuda") == torch.bfloat16


@gpu
def test_the_compiled_training_step_on_cuda(tiny_data, tmp_path) -> None:
    from ablate.fit import build_planner
    from ablate.data.module import STLDataModule
    from backbones.networks import compile_for_training
    from encoders import to_device

    planner, _ = build_planner(compose(SMALL), read_json(tiny_data / MANIFEST)["stats"])
    planner = planner.to("cuda").train()
    enc = type(planner.encoder)
    module = STLDataModule(tiny_data, batch_size=8, featurize=enc.featurize, collate=enc.collate)
    module.setup()
    batch = to_device(next(iter(module.train_dataloader())), "cuda")

    def loss_and_grads():
        torch.manual_seed(0)  # the same noise and times for both
        planner.zero_grad()
        loss = planner.backbone.loss(planner.rows(batch), planner.condition(batch["cond"], batch["x0"]))
        loss.backward()
        return loss.detach(), [p.grad.clone() for p in planner.backbone.net.parameters()]

    eager = loss_and_grads()
    compile_for_training(planner.backbone)
    compiled = loss_and_grads()
    assert "compiled_net" in planner.backbone.__dict__  # compiling worked (no eager fallback)
    torch.testing.assert_close(compiled[0], eager[0], rtol=1e-3, atol=1e-4)
    for a, b in zip(compiled[1], eager[1]):
        torch.testing.assert_close(a, b, rtol=1e-2, atol=1e-3)
    # and through ablate fit: trainer.compile=true on the GPU
    folder = tmp_path / "compiled"
    assert main(["fit", f"data.path={tiny_data}", f"run.dir={folder}", "trainer.accelerator=gpu",
                 "trainer.compile=true", "trainer.max_epochs=1", "logger.wandb=disabled", "eval.n_specs=1",
                 "eval.samples=4", "eval.ode_steps=2", "eval.splits=[val]", "trainer.batch_size=8", *SMALL]) == 0
    assert json.loads((folder / "results.json").read_text())["metrics"]["val"]["n_specs"] == 1
