"""The figures people look at, read back through their matplotlib objects: the ODE-step curves
(step counts as log-x ticks, a marker per step count, interval bands), the per-template grouped
bars (error bars, n on every bar, a stub for a zero rate) and the learning curves (one colour
per label, val solid, train dashed, log y). The data come from tests/test_report.py's
synthetic runs root."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
from matplotlib.collections import PathCollection, PolyCollection
from matplotlib.container import ErrorbarContainer

from reports import figures, names, views
from reports.figures.common import n_label
from reports.gather import gather
from test_report import EPOCHS, classical_root, learned_run, synthetic  # noqa: F401 (synthetic: a fixture)

matplotlib.use("Agg")


@pytest.fixture
def drawn(monkeypatch) -> dict:
    """The figures saved while the test runs, by name."""
    from reports import io

    kept, save = {}, io.save_figure

    def keep(fig, folder, name, dpi=110):
        kept[name] = fig
        return save(fig, folder, name, dpi)

    monkeypatch.setattr(io, "save_figure", keep)
    return kept


def legend_texts(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_ode_steps_ticks_are_the_step_counts_with_markers_and_bands(synthetic, drawn, tmp_path) -> None:  # noqa: F811
    rows = views.at_scale(gather(synthetic).rows, "cpu")
    result = figures.ode_steps(rows, tmp_path)
    linear, dubins = drawn["ode_steps"].axes
    assert linear.get_title() == "linear" and linear.get_xscale() == "log"
    assert [t.get_text() for t in linear.get_xticklabels()] == ["1", "2", "5", "10", "25", "50", "100"]
    assert list(linear.get_xticks(minor=True)) == []
    assert [t.get_text() for t in dubins.get_xticklabels()] == ["2", "100"]  # its run's and the paper's points
    points = [r for r in result.records if (r["env"], r["series"]) == ("linear", "gcn+flow")]
    assert [p["ode_steps"] for p in points] == [1, 2, 5, 10, 25, 50, 100]
    val, train = [line for line in linear.lines if line.get_marker() in ("o", "s")]  # not the error bars' caps
    assert (val.get_linestyle(), val.get_marker(), train.get_linestyle(), train.get_marker()) == ("-", "o", "--", "s")
    assert list(val.get_xdata()) == [1, 2, 5, 10, 25, 50, 100]
    assert list(val.get_ydata()) == pytest.approx([p["val"] for p in points])
    (band,) = [c for c in linear.collections if isinstance(c, PolyCollection)]  # the val interval
    ys = band.get_paths()[0].vertices[:, 1]
    assert ys.min() == pytest.approx(min(p["val_ci"][0] for p in points))
    assert ys.max() == pytest.approx(max(p["val_ci"][1] for p in points))
    assert len([c for c in linear.containers if isinstance(c, ErrorbarContainer)]) == 1  # the train interval
    assert legend_texts(linear) == ["TeLoGraF", "val (band: 95% CI)", "train (bars: 95% CI)"]  # reports.names
    assert "paper TeLoGraF val" in legend_texts(dubins)


def test_template_bars_group_labels_with_error_bars_and_n(synthetic, drawn, tmp_path) -> None:  # noqa: F811
    rows = views.at_scale(gather(synthetic).rows, "cpu")
    result = figures.templates_bars(rows, tmp_path)
    assert [p.name for p in result.paths] == ["templates_bars.pdf", "templates_bars.png"]
    fig = drawn["templates_bars"]
    linear = [ax for ax in fig.axes if ax.get_title() == "linear"][0]
    recs = [r for r in result.records if r["env"] == "linear"]
    assert [t.get_text() for t in linear.get_xticklabels()] == ["I single", "II multi", "III sequential", "IV partial"]
    # one display name per method, as in every figure (reports.names)
    assert legend_texts(linear) == [names.display_name(r) for r in recs]
    assert "TeLoGraF Fast" in legend_texts(linear) and "Grad" in legend_texts(linear)
    assert len([c for c in linear.containers if isinstance(c, ErrorbarContainer)]) == len(recs)
    # n on every bar, label by label, template by template
    # n on every bar, specifications x seeds where seeds are pooled
    assert [t.get_text() for t in linear.texts] == [n_label({"n_n": r[f"{t}_n"], "n_shape": r[f"{t}_shape"]}, "n")
                                                     for r in recs for t in views.TEMPLATES]
    (gcn,) = [r for r in recs if r["label"] == "gcn+flow (10 steps)"]
    assert gcn["single_n"] == 10 and gcn["single_shape"] == (5, 2)  # both seeds pooled: 5 specs x 2
    assert "n=5x2" in [t.get_text() for t in linear.texts]
    heights = [bar.get_height() for bar in linear.patches]
    assert heights == pytest.approx([r[t] for r in recs for t in views.TEMPLATES])


def test_a_zero_template_rate_is_a_stub_under_its_interval(tmp_path, drawn) -> None:
    learned_run(tmp_path, "zero", "linear", "gcn", "flow", evals=[("", 10, 0, {"val": (0.0, 0.1)})])
    result = figures.templates_bars(gather(tmp_path / "runs").rows, tmp_path / "o")
    (rec,) = result.records
    assert [rec[t] for t in views.TEMPLATES] == [0.0] * 4 and rec["single_ci"][1] > 0.4
    (ax,) = drawn["templates_bars"].axes
    (stubs,) = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert np.allclose(stubs.get_offsets()[:, 1], 0) and len(stubs.get_offsets()) == 4
    assert [t.get_text() for t in ax.texts] == ["n=5"] * 4


def test_learning_curves_one_colour_per_label_val_solid_train_dashed(synthetic, drawn, tmp_path) -> None:  # noqa: F811
    result = figures.learning_curves(gather(synthetic).rows, tmp_path)
    titles = {ax.get_title(): ax for ax in drawn["learning_curves"].axes}
    linear, dubins = titles["runs: linear, flow-matching loss"], titles["runs: dubins, flow-matching loss"]
    assert "runs: linear, DDPM loss" in titles  # DDPM's loss is another number: a panel of its own
    assert linear.get_yscale() == "log"  # 2.2 down to 0.3: more than a factor of 5
    runs = [c for c in result.records if c["env"] == "linear" and c["backbone"] != "ddpm"]
    assert len(linear.lines) == 2 * len(runs) and len(dubins.lines) == 2
    assert {line.get_linestyle() for line in linear.lines} == {"-", "--"}
    assert all(len(line.get_xdata()) == EPOCHS for line in linear.lines)
    colours = {}
    for c, (val, train) in zip(runs, zip(linear.lines[::2], linear.lines[1::2])):
        assert (val.get_linestyle(), train.get_linestyle()) == ("-", "--") and val.get_color() == train.get_color()
        colours.setdefault(c["label"], set()).add(val.get_color())
    assert all(len(v) == 1 for v in colours.values()) and len({next(iter(v)) for v in colours.values()}) == len(colours)
    assert "gcn+flow (2 runs)" in legend_texts(linear) and legend_texts(linear)[-2:] == ["val", "train"]


def test_classical_methods_have_no_learning_curves(tmp_path) -> None:
    root = classical_root(tmp_path / "runs")
    result = figures.learning_curves(gather(root).rows, tmp_path / "o")
    assert result.paths is None and "logs/metrics.csv" in result.reason


def test_a_saved_figure_has_the_same_bytes_each_time(tmp_path) -> None:
    import matplotlib.pyplot as plt

    from reports.io import save_figure

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    first = [p.read_bytes() for p in save_figure(fig, tmp_path / "a", "f")]
    second = [p.read_bytes() for p in save_figure(fig, tmp_path / "b", "f")]
    plt.close(fig)
    assert first == second and b"CreationDate" not in first[0]


@pytest.mark.parametrize("sets, title", [(["all"], "scale=study; every specification"),
                                         (["solved", None], "scale=study; solved-only: the specifications the data generator solved"),
                                         (["all", "solved"], "scale=study; every specification beside the solved-only ones")])
def test_a_figures_title_names_its_scale_and_specifications(sets, title) -> None:
    from matplotlib.figure import Figure

    from reports.figures.common import _scale_title

    fig = Figure()
    _scale_title(fig, [{"scale": "study", "specs": s} for s in sets])  # None: results from before eval.specs
    assert fig._suptitle.get_text() == title


def test_scene_goals_of_a_nested_chain_are_numbered_in_the_order_they_are_reached() -> None:
    from ablate.stl import parse
    from reports.figures.scenes import goal_order, legend

    chain = parse("F[0,20] (circle(1, 1, 0.5) & F[0,20] (circle(-1, 2, 0.5) & F[0,10] circle(3, 0, 0.5)))"
                  " & G[0,60] !circle(0, 0, 1)")
    assert goal_order(chain) == {(1.0, 1.0): 1, (-1.0, 2.0): 2, (3.0, 0.0): 3}  # the avoided disc has no number
    assert goal_order(parse("F[0,20] circle(1, 1, 0.5) & F[0,30] circle(2, 2, 0.5)")) == {}  # no order to show
    handles, labels = legend(3, executed=True, maze=True)
    assert labels == ["goal (reach)", "obstacle (avoid)", "wall", "start", "best plan", "2nd", "3rd",
                      "executed in the simulator (x: its end)"] and len(handles) == len(labels)
