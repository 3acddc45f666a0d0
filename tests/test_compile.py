"""``trainer.compile``: training calls of a backbone's network go through torch.compile, with
the same results; other calls stay eager; the state dict is unchanged; a failing compiler
falls back to eager with a warning."""

from __future__ import annotations

import copy

import pytest
import torch

import ablate.fit
import backbones
from ablate.cli import main
from ablate.fit import load_run
from backbones.networks import call_network, compile_for_training

SMALL = {"channels": 2, "horizon": 16, "cond_dim": 6, "dim": 8}


class CountingBackend:
    """A torch.compile backend that runs the traced graph as is and counts compilations."""

    def __init__(self) -> None:
        self.compiles = 0

    def __call__(self, graph, example_inputs):
        self.compiles += 1
        return graph.forward


@pytest.mark.parametrize("name", ["flow", "ddpm"])
def test_only_training_calls_are_compiled_and_the_state_dict_is_unchanged(name: str) -> None:
    torch.manual_seed(0)
    model = backbones.make(name, **SMALL, net="mlp")  # the U-Net's wiring, traced in a fraction of the time
    keys = list(model.state_dict())
    backend = CountingBackend()
    compile_for_training(model, backend=backend)
    assert list(model.state_dict()) == keys
    assert [n for n, _ in model.named_modules()] == [n for n, _ in backbones.make(name, **SMALL, net="mlp").named_modules()]
    x, t, cond = torch.randn(3, 16, 2), torch.rand(3), torch.randn(3, 6)
    with torch.no_grad():
        call_network(model, x, t, cond)  # no gradients: eager
    model.eval()
    call_network(model, x, t, cond)  # eval mode: eager
    assert backend.compiles == 0
    model.train()
    model.loss(torch.randn(3, 16, 2), cond).backward()
    assert backend.compiles == 1
    model.loss(torch.randn(5, 16, 2), torch.randn(5, 6)).backward()  # another batch size: same graph
    assert backend.compiles == 1


def test_compiled_training_step_matches_eager() -> None:
    """The inductor-compiled forward and backward give the eager loss and gradients, to fp32
    rounding (the MLP network: the same wiring as the U-Net's, compiled in a fraction of the time)."""
    torch.manual_seed(0)
    eager = backbones.make("flow", **SMALL, net="mlp")
    compiled = copy.deepcopy(eager)
    compile_for_training(compiled)
    x1, cond = torch.randn(4, 16, 2), torch.randn(4, 6)
    losses = []
    for model in (eager, compiled):
        torch.manual_seed(1)  # the same noise and times
        loss = model.loss(x1, cond)
        loss.backward()
        losses.append(loss.detach())
    torch.testing.assert_close(losses[1], losses[0], rtol=1e-5, atol=1e-6)
    for (name, a), b in zip(eager.named_parameters(), compiled.parameters(), strict=True):
        scale = a.grad.abs().max().item()
        torch.testing.assert_close(b.grad, a.grad, rtol=1e-4, atol=1e-5 * scale, msg=lambda m, name=name: f"{name}: {m}")


def test_a_failing_compiler_falls_back_to_eager_with_a_warning() -> None:
    def broken(graph, example_inputs):
        raise RuntimeError("no C++ compiler")

    torch.manual_seed(0)
    model = backbones.make("flow", **SMALL, net="mlp")
    compile_for_training(model, backend=broken)
    x, t, cond = torch.randn(3, 16, 2), torch.rand(3), torch.randn(3, 6)
    with pytest.warns(UserWarning, match="trainer.compile: compiling the network failed"):
        out = call_network(model, x, t, cond)
    torch.testing.assert_close(out, model.net(x, t, cond))
    assert "compiled_net" not in model.__dict__  # eager from then on


@pytest.mark.heavy(12)
def test_fit_with_trainer_compile_trains_compiled_and_saves_plain_weights(tiny_data, tmp_path, monkeypatch) -> None:
    backend = CountingBackend()
    monkeypatch.setattr(ablate.fit, "compile_for_training", lambda backbone: compile_for_training(backbone, backend))
    run = tmp_path / "run"
    assert main(["fit", f"data.path={tiny_data}", f"run.dir={run}", "trainer.max_epochs=1", "trainer.compile=true",
                 "logger.wandb=disabled", "eval.n_specs=1", "eval.samples=2", "eval.ode_steps=1", "eval.splits=[val]",
                 "trainer.batch_size=8", "encoder.hidden=16", "encoder.out_dim=16", "model.dim=8",
                 "model.x0_dim=8"]) == 0
    assert backend.compiles >= 1  # the training steps went through torch.compile
    _, planner, _ = load_run(run)  # the checkpoint holds the network's own keys
    assert not any("_orig_mod" in key or "compiled" in key for key in planner.state_dict())
