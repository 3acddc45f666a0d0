"""Example scenes: one run's planned trajectories on val specifications, from its scenes file."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from reports.figures.common import Drawn, _skip, save


def scenes(root: Path, out: Path, choice: Path | None = None) -> Drawn:
    """The example scenes of one scenes file (``choice``: a file or a run folder; default the
    newest ``scenes*.json`` under ``root``, see :mod:`reports.scenes`), each drawn by its env
    with its best planned trajectories and, for simulated envs, the executed path (dashed
    black); records: spec, template, formula, best robustness, satisfied, executed, run."""
    import envs
    from ablate.stl import parse
    from reports.scenes import HOW, pick, read_scenes

    path = pick(root, choice)
    if path is None:
        return _skip("scenes", f"no scenes file (scenes*.json) under {choice or root}; {HOW}")
    try:
        found = read_scenes(path)
        env = envs.make(found.env)
        formulas = [parse(s.formula) for s in found.scenes]
    except ValueError as exc:  # a file that is not a scenes file, an unknown env, bad STL text
        return _skip("scenes", f"could not draw {path}: {exc}")
    cols = min(len(found.scenes), 4)
    rows = -(-len(found.scenes) // cols)
    fig = Figure(figsize=(3.2 * cols, 3.4 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    ordered = False
    for i, (ax, s, formula) in enumerate(zip(axes, found.scenes, formulas)):
        verdict = "satisfied" if s.satisfied else "violated"
        what = "executed rho" if s.executed is not None else "rho"
        env.draw(ax, formula, s.planned, x0=s.x0, title=f"{s.template} #{s.spec}: {what} {s.best_rho:.2f} ({verdict})")
        if s.executed is not None:
            ax.plot(s.executed[:, 0], s.executed[:, 1], color="black", ls="--", lw=1.4)
            ax.plot(s.executed[-1, 0], s.executed[-1, 1], "kx", ms=5)
        for (x, y), order in goal_order(formula).items():
            ax.text(x, y, str(order), ha="center", va="center", fontsize=8, weight="bold", zorder=8)
            ordered = True
        if i + cols >= len(found.scenes):  # the bottom panel of its column
            ax.set_xlabel("x", fontsize=7, labelpad=-6)
        if i % cols == 0:
            ax.set_ylabel("y", fontsize=7, labelpad=-8)
    for ax in axes[len(found.scenes):]:
        ax.set_visible(False)
    executed = any(s.executed is not None for s in found.scenes)
    shown = max(len(s.planned) for s in found.scenes)
    handles, labels = legend(shown, executed, maze=found.env in ("pointmaze", "antmaze"))
    fig.suptitle(f"{Path(found.run).name} ({path.name}): the {shown} best-ranked plans of each specification"
                 + ("; bold numbers: the order nested goals are reached in" if ordered else ""), fontsize=8)
    fig.tight_layout(rect=(0, 0.07 if rows == 1 else 0.04, 1, 1))
    fig.legend(handles, labels, loc="lower center", ncol=len(handles), fontsize=7, frameon=False)
    records = [{"spec": s.spec, "template": s.template, "formula": s.formula, "best_rho": s.best_rho,
                "satisfied": s.satisfied, "executed": s.executed is not None, "run": found.run,
                "file": str(path)} for s in found.scenes]
    return Drawn("scenes", save(fig, out, "scenes"), records=records)


def goal_order(formula) -> dict[tuple[float, float], int]:
    """Where (x, y) each goal of a nested ``F`` chain sits -> its place in the order it must be
    reached (1 for the outermost ``F``'s goal, 2 for the goal of the ``F`` inside it, ...); empty
    for a formula without nested ``F`` (its goals have no order)."""
    from ablate.stl.formula import Atom, Eventually, Not

    found: dict[tuple[float, float], int] = {}

    def visit(node, depth: int) -> None:
        if isinstance(node, Not):
            return  # an avoided region is no goal
        if isinstance(node, Atom) and depth and _centre(node) is not None:
            found.setdefault(_centre(node), depth)
        for child in node.children:
            visit(child, depth + isinstance(node, Eventually))

    visit(formula, 0)
    return found if max(found.values(), default=0) > 1 else {}


def _centre(atom) -> tuple[float, float] | None:
    if hasattr(atom, "center"):
        return tuple(float(v) for v in atom.center[:2])
    if hasattr(atom, "x") and hasattr(atom, "y"):
        return float(atom.x), float(atom.y)
    return None


def legend(shown: int, executed: bool, maze: bool) -> tuple[list, list[str]]:
    """Proxy artists and labels: regions, the start, the plans in rank order, the executed path."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color="tab:green", alpha=0.35), Patch(color="tab:red", alpha=0.35)]
    labels = ["goal (reach)", "obstacle (avoid)"]
    if maze:
        handles.append(Patch(color="0.55"))
        labels.append("wall")
    handles.append(Line2D([], [], color="black", marker="o", ls="", ms=4))
    labels.append("start")
    ranks = ["best plan", "2nd", "3rd"] + [f"{i}th" for i in range(4, shown + 1)]
    for i, name in enumerate(ranks[:shown]):
        handles.append(Line2D([], [], color=f"C{i}", lw=1.5))
        labels.append(name)
    if executed:
        handles.append(Line2D([], [], color="black", ls="--", lw=1.4, marker="x", ms=5))
        labels.append("executed in the simulator (x: its end)")
    return handles, labels
