"""``ablate plan``'s figure: the windows a formula's best path is checked against, where a
path meets them (hand-made paths), and the caption."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest
import torch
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


def test_windows_are_every_temporal_node_at_any_depth():
    f = parse("F[0,20] circle(1, 1, 0.5) & (G[5,10] circle(0, 0, 3) | F[2,8] (circle(2, 2, 1) & circle(2, 2, 2)))"
              " & F[0,30] F[0,5] circle(3, 3, 0.5) & G[0,9] !box(0, 0, 1)")
    assert [str(node) for node in windows(f)] == [
        "F[0,20] circle(1, 1, 0.5)", "G[5,10] circle(0, 0, 3)", "F[2,8] (circle(2, 2, 1) & circle(2, 2, 2))",
        "F[0,30] F[0,5] circle(3, 3, 0.5)", "F[0,5] circle(3, 3, 0.5)", "G[0,9] !box(0, 0, 1)"]


def test_nested_windows_count_from_where_their_parent_is_met():
    # from (0, 0) to (2, 0) in steps 0..10 (0.2 a step), then to (2, 2) in steps 10..20
    path = path_through([(0, 0), (2, 0), (2, 2)])
    f = parse("F[0,30] (circle(2, 0, 0.3) & F[0,5] circle(2, 1, 0.3)) & G[0,4] !box(2, 2, 1)"
              " & (!circle(2, 2, 0.5)) U[0,20] circle(2, 1.4, 0.1)")
    marks = window_marks(f, path)
    assert [(m["kind"], m["a"], m["b"], m["met"], m["step"], m["nested"]) for m in marks] == [
        ("F", 0, 30, True, 9, False),   # (2, 0) +- 0.3: first at x = 1.8, step 9 ...
        ("F", 9, 14, True, 14, True),   # ... where the inner F looks from: (2, 1) within 0.3 first at step 14
        ("G", 0, 4, True, 0, False),    # the box around (2, 2) is far from steps 0..4: the negation holds
        ("U", 0, 20, True, 17, False)]  # (2, 1.4) at step 17, outside circle(2, 2, 0.5) until then (y < 1.5)
    pos = torch.as_tensor(path[None], dtype=torch.float32)
    for node, mark in zip(windows(f), marks):  # the top-level outcomes are the robustness's verdicts
        if not mark["nested"]:
            assert mark["met"] == bool(node.robustness(pos)[0] > 0), mark
    text = caption(f, marks, 0.5, 8, 2, best=-0.25, load_seconds=1.5)
    assert "F[0,5] circle(2, 1, 0.3) (steps 9..14): met at t=14" in text
    assert "the best plan FAILS the formula (robustness -0.250)" in text
    assert text.endswith("run loaded in 1.50 s; planned in 0.50 s (8 samples, 2 ODE steps, rollouts scored)")
    assert "FAILS" not in caption(f, marks, 0.5, 8, 2, best=0.1)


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
