"""Precision settings: ``auto`` resolves by the hardware, bf16 sampling keeps its outputs and
guidance in fp32 and stays close to fp32 sampling."""

from __future__ import annotations

import pytest
import torch
from planners import tiny_planner

from ablate import precision
from ablate.config import compose
from ablate.fit import learned_config
from ablate.precision import lists_native_bf16, sampling_dtype, trainer_precision
from ablate.stl import parse

X0 = torch.tensor([-3.0, -3.0])
FORMULA = parse("F[0,63] circle(2, 2, 0.8) & G[0,63] !circle(0, 0, 1)")


def test_cpu_flags_decide_native_bf16() -> None:
    assert lists_native_bf16("flags : fpu avx2 avx512f amx_bf16 amx_tile")
    assert lists_native_bf16("flags : fpu avx512f avx512_bf16")
    assert not lists_native_bf16("flags : fpu avx2 avx512f avx512bw")  # bf16 would be emulated


@pytest.mark.parametrize("native", [True, False])
def test_auto_resolves_to_bf16_only_where_native(native, monkeypatch) -> None:
    monkeypatch.setattr(precision, "native_bf16", lambda device: native)
    assert trainer_precision("auto", "cpu") == ("bf16-mixed" if native else "32-true")
    assert sampling_dtype("auto", "cpu") == (torch.bfloat16 if native else None)
    assert trainer_precision("32-true", "cpu") == "32-true"  # explicit settings win
    assert sampling_dtype("fp32", "cpu") is None and sampling_dtype("bf16", "cpu") is torch.bfloat16


def test_unknown_sampling_precision_names_the_key() -> None:
    with pytest.raises(ValueError, match="eval.precision must be one of auto, bf16, fp32, got 'fp16'"):
        sampling_dtype("fp16", "cpu")
    assert learned_config(compose(["eval.precision=bf16"]).eval).precision == "bf16"


def tiny(tiny_data, backbone: str, *extra: str):
    planner, env = tiny_planner(tiny_data, backbone, *extra)
    enc = planner.encoder
    return planner, env, enc.to_device(enc.collate([enc.featurize(FORMULA)]))


@pytest.mark.parametrize("backbone", ["flow", "ddpm"])
def test_bf16_sampling_returns_fp32_close_to_fp32_sampling(tiny_data, backbone) -> None:
    planner, _, cond = tiny(tiny_data, backbone)
    full = planner.sample(cond, X0, 64, 10, generator=torch.Generator().manual_seed(0))
    half = planner.sample(cond, X0, 64, 10, generator=torch.Generator().manual_seed(0), dtype=torch.bfloat16)
    for a, b in zip(full, half):
        assert b.dtype == torch.float32 and b.shape == a.shape
        assert not torch.equal(a, b)  # the network did run in bf16
        assert (a - b).abs().mean() < 0.02 * a.std()  # same noise, same plans up to bf16 rounding


def test_guidance_runs_in_fp32_inside_bf16_sampling(tiny_data) -> None:
    planner, env, cond = tiny(tiny_data, "ctg", "encoder=goal")
    seen = []
    make_guide = planner.backbone.guide

    def recording_guide(*args):
        guide = make_guide(*args)

        def wrapped(x, t):
            seen.append((x.dtype, torch.is_autocast_enabled("cpu")))
            return guide(x, t)

        return wrapped

    planner.backbone.guide = recording_guide
    planner.sample(cond, X0, 8, 4, generator=torch.Generator().manual_seed(0), formula=FORMULA, env=env,
                   dtype=torch.bfloat16)
    assert seen and all(entry == (torch.float32, False) for entry in seen)
