"""``ablate plan``'s figure: the windows a formula's best path is checked against, where a
path meets them (hand-made paths), and the caption."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest
from matplotlib.figure import Figure

from ablate.plan_figure import caption, highlight, window_marks, windows
from ablate.stl import parse


def path_through(points: list[tuple[float, float]], steps_each: int = 10) -> np.ndarray:
    """Straight segments between ``points``, ``steps_each`` steps a segment: (T + 1, 2)."""
    out = [np.array(points[0], dtype=float)]
    for a, b in zip(points, points[1:]):
        for k in range(1, steps_each + 1):
            out.append(np.array(a) + (np.array(b) - np.array(a)) * k / steps_each)
    return np.stack(out)


def test_windows_are_the_top_level_temporal_atoms_only():
    f = parse("F[0,20] circle(1, 1, 0.5) & (G[5,10] circle(0, 0, 3) | F[2,8] (circle(2, 2, 1) & circle(2, 2, 2)))"
              " & F[0,30] F[0,5] circle(3, 3, 0.5)")
    assert [str(node) for node, _ in windows(f)] == ["F[0,20] circle(1, 1, 0.5)", "G[5,10] circle(0, 0, 3)"]


def test_where_a_path_meets_each_window():
    # from (0, 0) to (2, 0) in steps 0..10 (0.2 a step), then to (2, 2) in steps 10..20
    path = path_through([(0, 0), (2, 0), (2, 2)])
    f = parse("F[0,20] circle(2, 2, 0.5) & F[0,5] circle(2, 0, 0.3) & G[0,4] circle(0, 0, 1.0)"
              " & G[0,12] circle(0, 0, 1.0)")
    marks = window_marks(f, path)
    assert [(m["kind"], m["met"], m["step"]) for m in marks] == [
        ("F", True, 18),   # |(2, y) - (2, 2)| < 0.5 first at y = 1.6 (step 18)
        ("F", False, None),  # (2, 0) is reached at step 10, after the window [0, 5]
        ("G", True, 0),    # steps 0..4 are within 1 of the origin (x <= 0.8)
        ("G", False, 0)]   # step 5 (x = 1.0) is not strictly inside


def test_a_window_longer_than_the_path_is_checked_where_the_path_is():
    path = path_through([(0, 0), (1, 0)], steps_each=4)  # steps 0..4
    (mark,) = window_marks(parse("F[2,60] circle(1, 0, 0.1)"), path)
    assert (mark["met"], mark["step"]) == (True, 4)


def test_highlight_draws_the_path_and_the_caption_says_each_outcome():
    path = path_through([(0, 0), (2, 0), (2, 2)])
    f = parse("F[0,20] circle(2, 2, 0.5) & F[0,5] circle(2, 0, 0.3)")
    fig = Figure()
    ax = fig.subplots()
    marks = highlight(ax, f, path)
    assert len(ax.collections) == 1 and len(ax.collections[0].get_segments()) == len(path) - 1
    assert len(fig.axes) == 2  # the colour bar
    text = caption(f, marks, 1.234, 256, 10)
    assert "F[0,20] circle(2, 2, 0.5): met at t=18" in text
    assert "F[0,5] circle(2, 0, 0.3): not met in the window" in text
    assert text.endswith("planned in 1.23 s (256 samples, 10 ODE steps, rollouts scored)")


@pytest.mark.parametrize("width", [20, 40])
def test_the_caption_wraps_long_formulas(width):
    f = parse(" & ".join(f"F[0,{10 + i}] circle({i}, 1, 0.5)" for i in range(6)))
    lines = caption(f, [], 0.5, 8, 1, width=width).splitlines()
    assert all(len(line) <= width for line in lines[:-1]) and len(lines) > 2
