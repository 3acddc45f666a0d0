"""A fit prints its own lines only: no wandb warning or summary block, no Lightning tip, no
library deprecation warning; ``ablate -v`` keeps them. ``ablate --help`` reads as help."""

from __future__ import annotations

import json
import logging
import warnings

import pytest

from ablate.cli import main

QUICK = ["logger.wandb=offline", "trainer.max_epochs=1", "eval.n_specs=1", "eval.samples=2", "eval.ode_steps=1",
         "eval.splits=[val]", "trainer.batch_size=8", "encoder.hidden=16", "encoder.out_dim=16", "model.dim=8",
         "model.x0_dim=8"]
DEPRECATIONS = (DeprecationWarning, PendingDeprecationWarning, FutureWarning)


class Records(logging.Handler):
    """The messages that pass Lightning's rank-zero logger (its filters run before any
    handler), whichever stream its own handler was bound to when it was imported."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(str(record.msg))


@pytest.mark.heavy(30)
def test_a_fit_is_quiet_by_default_and_verbose_with_v(tiny_data, tmp_path, capfd, recwarn, monkeypatch):
    monkeypatch.delenv("WANDB_SILENT", raising=False)  # set by the command: undone after the test
    monkeypatch.delenv("ABLATE_VERBOSE", raising=False)  # likewise
    records = Records()
    logging.getLogger("lightning.pytorch.utilities.rank_zero").addHandler(records)
    assert main(["fit", f"data.path={tiny_data}", f"run.dir={tmp_path / 'quiet'}", *QUICK]) == 0
    out, err = capfd.readouterr()
    text = out + err
    assert "val: satisfaction" in out and (tmp_path / "quiet" / "wandb").is_dir()  # wandb still logs, offline
    for noise in ("wandb:", "anonymous", "Tip", "litlogger", "LeafSpec", "Run summary"):
        assert noise not in text, (noise, text)
    assert not [w for w in recwarn if issubclass(w.category, DEPRECATIONS)], [str(w.message) for w in recwarn]
    assert records.messages and not [m for m in records.messages if "Tip" in m], records.messages
    recwarn.clear()
    records.messages.clear()
    warnings.resetwarnings()
    warnings.simplefilter("default")
    monkeypatch.delenv("WANDB_SILENT", raising=False)
    assert main(["-v", "fit", f"data.path={tiny_data}", f"run.dir={tmp_path / 'loud'}", *QUICK]) == 0
    capfd.readouterr()
    logging.getLogger("lightning.pytorch.utilities.rank_zero").removeHandler(records)
    assert [m for m in records.messages if "Tip" in m], records.messages
    assert any(issubclass(w.category, FutureWarning) and "LeafSpec" in str(w.message) for w in recwarn), \
        [str(w.message) for w in recwarn]


def test_a_warning_of_the_project_still_shows(recwarn):
    from ablate import quiet

    quiet.apply(verbose=False)
    warnings.warn_explicit("ours", FutureWarning, "x.py", 1, module="ablate.fit")
    warnings.warn_explicit("theirs", FutureWarning, "y.py", 1, module="lightning.pytorch")
    assert [str(w.message) for w in recwarn] == ["ours"]


def test_help_reads_as_help(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "``" not in out and "The ``ablate`` command" not in out
    assert "Experiments on learning-based planning" in out and "-v, --verbose" in out


def test_the_suite_turns_the_projects_own_warnings_into_errors():
    """pyproject's filterwarnings: a UserWarning that a module of the project issues fails the
    test that triggers it; one of a library stays a warning."""
    with pytest.raises(UserWarning, match="ours"):
        warnings.warn_explicit("ours", UserWarning, "x.py", 1, module="backbones.mish")
    with pytest.warns(UserWarning, match="theirs"):
        warnings.warn_explicit("theirs", UserWarning, "y.py", 1, module="torch.nn.modules")


@pytest.mark.parametrize("flags, verbose", [([], False), (["-v"], True)])
def test_a_sweeps_cells_are_as_quiet_as_the_sweep(flags, verbose, monkeypatch, tmp_path):
    """A cell runs in its own process (python -m ablate.sweep.cell): it takes the sweep's -v."""
    from ablate import quiet
    from ablate.sweep import cell

    monkeypatch.delenv(quiet.VERBOSE_ENV, raising=False)
    assert main([*flags, "stl", "show", "true"]) == 0  # any command sets it for its children
    seen = []
    monkeypatch.setattr(quiet, "apply", seen.append)
    monkeypatch.setattr(cell, "run_cell", lambda c, folder: folder)
    record = {"id": "x", "label": "x", "overrides": [], "evals": [[]], "method": None, "values": {}}
    (tmp_path / "cell.json").write_text(json.dumps(record))
    assert cell.main([str(tmp_path / "cell.json")]) == 0
    assert seen == [verbose]
