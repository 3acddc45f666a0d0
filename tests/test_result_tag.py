"""``result_tag``: one results file per distinct eval settings, with a safe, readable name."""

from __future__ import annotations

import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ablate.evaluate import result_tag

SAFE = re.compile(r"-[a-z0-9._~-]+")
LEFT_OUT = ("run.", "data.path=")


def kept(overrides: list[str]) -> tuple[str, ...]:
    """What the tag depends on: folders and paths are left out."""
    return tuple(o for o in overrides if not o.startswith(LEFT_OUT))


# near-collisions are likely from a small alphabet (the old tag dropped '=', '-' and the rest)
tricky = st.text(alphabet="ab1e.=-_~/ A\u00e9", max_size=7)
keys = st.sampled_from(["split", "splits", "env", "specs", "spec", "ode_steps", "refine_lr", "refine_stop_rho", "samples",
                        "n_specs", "model.x0_dim", "run.dir", "data.path", "a", "ab"])
values = st.one_of(st.sampled_from(["val", "train", "all", "solved", "sall", "-0.5", "0.5", "1e-3", "1e3", "[train,val]", "bf16", ""]),
                   tricky, st.text(max_size=4))
overrides = st.one_of(st.builds(lambda k, v: f"{k}={v}", keys, values), tricky, st.text(max_size=6))
override_lists = st.lists(overrides, max_size=5)


@settings(max_examples=300, deadline=None)
@given(st.lists(override_lists, min_size=2, max_size=8, unique_by=kept))
def test_distinct_settings_give_distinct_tags(lists) -> None:
    tags = [result_tag(o) for o in lists]
    assert len(set(tags)) == len(tags), list(zip(lists, tags))


@settings(max_examples=300, deadline=None)
@given(override_lists, st.lists(st.sampled_from(["run.dir=/x/../y", "data.path=/d", "run.resume=true"])))
def test_tags_are_safe_file_names_and_leave_paths_out(items, paths) -> None:
    tag = result_tag(items)
    assert SAFE.fullmatch(tag), tag  # lower case too: safe on case-insensitive file systems
    assert len(f"results{tag}.json".encode()) < 255 - 20  # room for the atomic write's temporary name
    assert result_tag([*paths, *items]) == tag


@pytest.mark.parametrize("a,b", [
    (["refine_lr=1e-3"], ["refine_lr=1e3"]),
    (["refine_stop_rho=-0.5"], ["refine_stop_rho=0.5"]),
    (["ab=c"], ["a=bc"]),
    (["split=val"], ["split=Val"]),
    (["ood=1", "samples=2"], ["ood=1-samples=2"]),
    ([], ["eval"]),
    (["x=" + "9" * 300], ["x=" + "9" * 301]),
])
def test_the_old_collisions_are_told_apart(a, b) -> None:
    assert result_tag(a) != result_tag(b)


def test_common_tags_are_unchanged() -> None:
    """Existing run folders keep their results: the readable form of plain settings is the old one."""
    assert result_tag(["split=val", "ode_steps=100"]) == "-splitval-ode_steps100"
    assert result_tag(["split=val", "n_specs=64", "samples=256", "refine_lr=0.1", "refine_stop_rho=0.05"]) == (
        "-splitval-n_specs64-samples256-refine_lr0.1-refine_stop_rho0.05")
    assert result_tag(["env=linear", "seed=0", "eval.samples=4", "run.dir=/tmp/x"]) == "-envlinear-seed0-eval.samples4"
    assert result_tag([]) == result_tag(["run.dir=/tmp/x"]) == "-eval"
    assert result_tag(["refine_lr=1e-3"]) == "-refine_lr1e~2d3"
    assert result_tag(["precision=bf16"]) == "-~precision~3dbf16"
    assert result_tag(["split=val", "specs=all"]) == "-splitval-specsall"
