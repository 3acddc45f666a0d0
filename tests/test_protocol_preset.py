"""``protocol=NAME`` merges ``configs/protocol/NAME.yaml`` after the groups: its ``all``
section, the selected encoder's and the selected env's; unknown names and keys are refused."""

from __future__ import annotations

import shutil

import pytest

from ablate import config
from ablate.config import ConfigError, compose


@pytest.fixture
def configs(tmp_path, monkeypatch):
    """A copy of the shipped configs whose protocol/trial.yaml the test writes."""
    root = tmp_path / "configs"
    shutil.copytree(config.CONFIG_DIR, root)
    monkeypatch.setattr(config, "CONFIG_DIR", root)
    return root


def test_the_default_is_strict_and_changes_nothing():
    assert compose([]).protocol == "strict"
    assert compose(["protocol=strict"]) == compose([])


def test_sections_apply_to_their_encoder_and_env_only(configs):
    (configs / "protocol" / "trial.yaml").write_text(
        "all: {eval: {samples: 7}}\nencoder: {gru: {layers: 9}}\nenv: {dubins: {model: {dim: 40}}}\n")
    gru_dubins = compose(["protocol=trial", "encoder=gru", "env=dubins"])
    assert (gru_dubins.eval.samples, gru_dubins.encoder.layers, gru_dubins.model.dim) == (7, 9, 40)
    gcn_linear = compose(["protocol=trial", "encoder=gcn"])
    assert gcn_linear.eval.samples == 7
    assert gcn_linear.encoder.layers == compose(["encoder=gcn"]).encoder.layers
    assert gcn_linear.model.dim == compose([]).model.dim


def test_command_line_overrides_win_over_the_protocol(configs):
    (configs / "protocol" / "trial.yaml").write_text("all: {eval: {samples: 7}}\n")
    assert compose(["protocol=trial", "eval.samples=3"]).eval.samples == 3


def test_an_unknown_key_in_a_protocol_file_names_the_file(configs):
    (configs / "protocol" / "trial.yaml").write_text("all: {eval: {sampels: 7}}\n")
    with pytest.raises(ConfigError, match=r"trial\.yaml.*sampels"):
        compose(["protocol=trial"])


def test_an_unknown_protocol_lists_the_choices():
    with pytest.raises(ConfigError, match=r"unknown protocol 'bogus'.*paper.*strict"):
        compose(["protocol=bogus"])
