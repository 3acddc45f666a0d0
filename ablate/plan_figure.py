"""What ``ablate plan`` adds to an env's drawing: the best path coloured by time, where it meets
each time window, and the formula and timing as the figure's text. Planar envs only (the
first two state dimensions are the x, y the predicates read)."""

from __future__ import annotations

import textwrap

import numpy as np
import torch

from ablate.stl import Formula, signal
from ablate.stl.formula import Always, Eventually, Until


def windows(formula: Formula) -> list[Formula]:
    """Every ``F[a,b]``, ``G[a,b]`` and ``U[a,b]`` node of the formula, at any depth, in
    formula order (pre-order)."""
    return [n for n in formula.walk() if isinstance(n, (Eventually, Always, Until))]


def window_marks(formula: Formula, path: np.ndarray) -> list[dict]:
    """Where a path (T + 1, >= 2) meets each window of :func:`windows`, in absolute steps. A
    node at the top (through ``&``, ``|``, ``!`` only) looks from step 0; one inside a
    temporal node from where its parent is checked: an ``F`` or ``U`` parent's first step
    that meets it (its window start where none does), a ``G`` parent's window start.
    ``F``: the first step in the window where its operand holds (None: never); ``G``:
    whether the operand holds at every step of the window; ``U``: the first step in the
    window where the right operand holds with the left one held until then. Records:
    ``text`` (the node), ``kind`` (F | G | U), ``a``, ``b`` (absolute), ``step``, ``met``,
    ``nested`` (inside another temporal node)."""
    pos = torch.as_tensor(np.asarray(path)[None, :, :2], dtype=torch.float32)
    last = pos.shape[1] - 1
    out = []

    def holds(node: Formula) -> np.ndarray:
        return (signal(node, pos)[0] > 0).numpy()

    def visit(node: Formula, offset: int, nested: bool) -> None:
        if not isinstance(node, (Eventually, Always, Until)):
            for child in node.children:
                visit(child, offset, nested)
            return
        a, b = offset + node.a, offset + node.b
        lo, hi = min(a, last), min(b, last)
        if isinstance(node, Until):
            left, right = holds(node.left), holds(node.right)
            hits = [t for t in range(lo, hi + 1) if right[t] and left[offset:t + 1].all()]
            step = hits[0] if hits else None
            kind, met = "U", step is not None
        elif isinstance(node, Eventually):
            hits = np.flatnonzero(holds(node.child)[lo:hi + 1])
            step = int(lo + hits[0]) if len(hits) else None
            kind, met = "F", step is not None
        else:
            span = holds(node.child)[lo:hi + 1]
            step, kind, met = lo, "G", bool(len(span)) and bool(span.all())
        out.append({"text": str(node), "kind": kind, "a": a, "b": b, "step": step, "met": met, "nested": nested})
        inner = step if step is not None and kind != "G" else lo
        for child in node.children:
            visit(child, inner, True)

    visit(formula, 0, False)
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
        if mark["kind"] in ("F", "U") and mark["met"]:
            x, y = xy[mark["step"]]
            ax.plot(x, y, "*", ms=11, color="gold", mec="black", mew=0.6, zorder=6)
            ax.annotate(f"t={mark['step']}", (x, y), xytext=(4, 4), textcoords="offset points", fontsize=6, zorder=7)
        elif mark["kind"] == "G":
            a, b = min(mark["a"], len(xy) - 1), min(mark["b"], len(xy) - 1)
            ax.plot(xy[a:b + 1, 0], xy[a:b + 1, 1], color="black", lw=5, alpha=0.25, zorder=4)
    return marks


def caption(formula: Formula, marks: list[dict], seconds: float, samples: int, steps: int, width: int = 70,
            best: float | None = None, load_seconds: float | None = None) -> str:
    """The formula wrapped to ``width``, whether the best plan fails it (``best`` <= 0), each
    window's outcome (a nested one with its absolute window), the time to load the run and
    the planning time."""
    lines = textwrap.wrap(str(formula), width)
    if best is not None and not best > 0:
        lines.append(f"the best plan FAILS the formula (robustness {best:.3f})")
    for m in marks:
        where = f" (steps {m['a']}..{m['b']})" if m.get("nested") else ""
        if m["kind"] in ("F", "U"):
            lines.append(f"{m['text']}{where}: " + (f"met at t={m['step']}" if m["met"] else "not met in the window"))
        else:
            lines.append(f"{m['text']}{where}: " + ("held over the window" if m["met"] else "broken in the window"))
    loaded = f"run loaded in {load_seconds:.2f} s; " if load_seconds is not None else ""
    lines.append(f"{loaded}planned in {seconds:.2f} s ({samples} samples, {steps} ODE steps, rollouts scored)")
    return "\n".join(lines)
