"""What ``ablate plan`` adds to an env's drawing: the best path coloured by time, where it meets
each time window, and the formula and timing as the figure's text. Planar envs only (the
first two state dimensions are the x, y the predicates read)."""

from __future__ import annotations

import textwrap

import numpy as np
import torch

from ablate.stl import Formula, signal
from ablate.stl.formula import Always, And, Atom, Eventually, Or


def windows(formula: Formula) -> list[tuple[Formula, Atom]]:
    """The ``F[a,b] atom`` and ``G[a,b] atom`` nodes reached from the root through ``&``/``|``
    only (their windows count from step 0), in formula order."""
    if isinstance(formula, (And, Or)):
        return [w for c in formula.children for w in windows(c)]
    if isinstance(formula, (Eventually, Always)) and isinstance(formula.child, Atom):
        return [(formula, formula.child)]
    return []


def window_marks(formula: Formula, path: np.ndarray) -> list[dict]:
    """Where a path (T + 1, >= 2) meets each window of :func:`windows`: ``F``: the first step
    in [a, b] inside the atom (None: never); ``G``: whether every step in [a, b] is inside.
    Records: ``text`` (the node), ``kind`` (F | G), ``a``, ``b``, ``step``, ``met``."""
    pos = torch.as_tensor(np.asarray(path)[None, :, :2], dtype=torch.float32)
    out = []
    for node, atom in windows(formula):
        inside = (signal(atom, pos)[0] > 0).numpy()
        a, b = node.a, min(node.b, len(inside) - 1)
        span = inside[a:b + 1]
        if isinstance(node, Eventually):
            hits = np.flatnonzero(span)
            step = int(a + hits[0]) if len(hits) else None
            out.append({"text": str(node), "kind": "F", "a": a, "b": node.b, "step": step, "met": step is not None})
        else:
            out.append({"text": str(node), "kind": "G", "a": a, "b": node.b, "step": a,
                        "met": bool(len(span)) and bool(span.all())})
    return out


def highlight(ax, formula: Formula, path: np.ndarray) -> list[dict]:
    """Draw ``path`` (T + 1, >= 2) coloured by time step with a colour bar, a star where it
    meets each F window and a bracket over each G window; returns :func:`window_marks`."""
    from matplotlib.collections import LineCollection

    xy = np.asarray(path)[:, :2]
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    line = LineCollection(segments, cmap="viridis", lw=2.4, zorder=5)
    line.set_array(np.arange(len(segments)))
    ax.add_collection(line)
    bar = ax.figure.colorbar(line, ax=ax, fraction=0.046, pad=0.04)
    bar.set_label("time step of the best plan", fontsize=7)
    bar.ax.tick_params(labelsize=6)
    marks = window_marks(formula, path)
    for mark in marks:
        if mark["kind"] == "F" and mark["met"]:
            x, y = xy[mark["step"]]
            ax.plot(x, y, "*", ms=11, color="gold", mec="black", mew=0.6, zorder=6)
            ax.annotate(f"t={mark['step']}", (x, y), xytext=(4, 4), textcoords="offset points", fontsize=6, zorder=7)
        elif mark["kind"] == "G":
            b = min(mark["b"], len(xy) - 1)
            ax.plot(xy[mark["a"]:b + 1, 0], xy[mark["a"]:b + 1, 1], color="black", lw=5, alpha=0.25, zorder=4)
    return marks


def caption(formula: Formula, marks: list[dict], seconds: float, samples: int, steps: int, width: int = 70) -> str:
    """The formula wrapped to ``width``, each window's outcome and the planning time."""
    lines = textwrap.wrap(str(formula), width)
    for m in marks:
        if m["kind"] == "F":
            lines.append(f"{m['text']}: " + (f"met at t={m['step']}" if m["met"] else "not met in the window"))
        else:
            lines.append(f"{m['text']}: " + ("held over the window" if m["met"] else "broken in the window"))
    lines.append(f"planned in {seconds:.2f} s ({samples} samples, {steps} ODE steps, rollouts scored)")
    return "\n".join(lines)
