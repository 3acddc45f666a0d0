"""ablate config: the composed config (every key, value, type, allowed values, comment) and
the groups' choices; ablate fit / eval --help point to it."""

from __future__ import annotations

import pytest

from ablate.cli import main
from ablate.cli.config import comments, leaves
from ablate.config import CONFIG_DIR, compose


def rows(out: str) -> dict[str, list[str]]:
    """The table's rows by key: [value, type, rest of the line]."""
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("key "))
    out = {}
    for line in lines[header + 2:]:
        key, value, kind, *rest = line.split(maxsplit=3)
        out[key] = [value, kind, rest[0] if rest else ""]
    return out


def test_every_key_is_printed_with_its_value_type_and_comment(capsys) -> None:
    assert main(["config", "--wide"]) == 0
    table = rows(capsys.readouterr().out)
    cfg = compose([])
    assert list(table) == [key for key, _ in leaves(cfg)]
    assert table["seed"][:2] == ["0", "int"]
    assert table["optim.lr"][:2] == ["0.0005", "float"] and "a finite number > 0" in table["optim.lr"][2]
    assert table["trainer.compile"][:2] == ["false", "bool"]
    assert table["trainer.max_time"][:2] == ["null", "any"]
    assert table["eval.splits"][:2] == ["[train,val]", "list"]
    assert table["data.path"][:2] == ["''", "str"]
    assert table["model.dim"][0] == "16"  # the cpu scale preset's value
    assert "per split" in table["eval.n_specs"][2]  # base.yaml's comment
    assert "one of gat, gcn, gin, goal, graph_transformer, gru, lm, transformer, treelstm" in table["encoder.name"][2]
    assert "one of mlp, unet" in table["model.net"][2]


def test_the_overrides_compose_the_config_shown(capsys) -> None:
    assert main(["config", "encoder=transformer", "backbone=ctg", "model.net=mlp", "trainer.max_epochs=3",
                 "scale=paper", "--wide"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("ablate fit encoder=transformer backbone=ctg")
    table = rows(out)
    assert table["encoder.name"][0] == "transformer" and table["encoder.heads"][:2] == ["2", "int"]
    assert "eager" in table["encoder.attention"][2]  # the group file's comment
    assert "guide during the last guide_steps Euler steps" in table["backbone.guide_steps"][2]
    assert table["trainer.max_epochs"][0] == "3" and table["model.net"][0] == "mlp"
    assert table["eval.samples"][0] == "1024"  # scale=paper


@pytest.mark.parametrize("argv,message", [
    (["trainer.max_epoch=3"], "unknown key 'trainer.max_epoch'; did you mean 'trainer.max_epochs'?"),
    (["encoder=gruu"], "unknown encoder 'gruu'"),
    (["trainer.max_epochs=0"], "trainer.max_epochs=0: must be >= 1"),
    (["encodr"], "'encodr' is neither key=value nor a group; did you mean 'encoder'?"),
    (["encoder", "env=dubins"], "not both"),
    (["--groups", "env=dubins"], "not both"),
])
def test_bad_arguments_are_one_line_errors(capsys, argv, message) -> None:
    assert main(["config", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ablate config: error:") and message in err and len(err.strip().splitlines()) == 1, err


def test_groups_lists_every_groups_choices(capsys) -> None:
    from backbones.networks import NETWORKS

    assert main(["config", "--groups"]) == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line.split(maxsplit=2)[1:] for line in out.splitlines()[2:] if line.strip()}
    for group in ("encoder", "backbone", "env", "scale"):
        files = sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml"))
        default, choices = lines[group]
        assert choices.split(", ") == files and default == str(compose([])[group] if group == "scale"
                                                                   else compose([])[group].name)
    assert lines["model.net"] == ["unet", ", ".join(sorted(NETWORKS))]


def test_a_group_lists_its_choices_with_their_settings(capsys) -> None:
    assert main(["config", "encoder", "scale", "model.net"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("encoder: 10 choices, default gcn; choose one with encoder=NAME")
    line = next(line for line in out.splitlines() if line.strip().startswith("transformer "))
    assert "heads=2" in line and "attention=eager" in line
    assert "paper  data.n_specs=40000" in out and "The paper's sizes" in out
    assert "model.net: 2 choices, default unet" in out


def test_comments_follow_the_nesting() -> None:
    notes = comments(CONFIG_DIR / "base.yaml")
    assert notes["eval.n_specs"] == "per split" and "n_specs" not in notes
    assert notes["run.dir"].startswith("default: $ABLATE_HOME/runs/")
    assert notes["data.n_specs"].startswith("specifications generated") and "demos_per_spec" not in notes


def test_the_table_fits_100_columns_and_keeps_every_key_and_comment(capsys) -> None:
    assert main(["config"]) == 0
    out = capsys.readouterr().out
    assert max(map(len, out.splitlines())) <= 100
    assert main(["config", "--wide"]) == 0
    wide = capsys.readouterr().out.splitlines()
    start = wide[1].index("comment")
    notes = {line.split()[0]: line[start:].strip() for line in wide[3:]}
    keys = [line.split()[0] for line in out.splitlines()[4:] if not line.startswith(" ")]
    assert keys == list(notes) and len(keys) > 50
    text = "".join(out.split())
    for key, note in notes.items():  # each comment is there, wrapped (at spaces or after hyphens)
        assert note and "".join(note.split()) in text, key


def test_every_key_of_every_choice_has_a_comment() -> None:
    """Each key that ablate config shows, under every choice of every group, has a comment in
    base.yaml or its group file."""
    from ablate.cli.config import choices, config_table
    from ablate.config import GROUPS

    missing = []
    for group in GROUPS:
        for choice in choices(group):
            lines = config_table([f"{group}={choice}"], wide=True).splitlines()
            start = lines[1].index("comment")
            missing += [f"{group}={choice}: {line.split()[0]}" for line in lines[3:] if not line[start:].strip()]
    assert not missing, missing


@pytest.mark.parametrize("command", ["fit", "eval"])
def test_fit_and_eval_help_point_to_ablate_config(capsys, command) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert exit_info.value.code == 0 and "ablate config" in out
    if command == "fit":
        assert "ablate config --groups" in out
