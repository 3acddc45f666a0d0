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
    for ax, s, formula in zip(axes, found.scenes, formulas):
        verdict = "satisfied" if s.satisfied else "violated"
        what = "executed rho" if s.executed is not None else "rho"
        env.draw(ax, formula, s.planned, x0=s.x0, title=f"{s.template} #{s.spec}: {what} {s.best_rho:.2f} ({verdict})")
        if s.executed is not None:
            ax.plot(s.executed[:, 0], s.executed[:, 1], color="black", ls="--", lw=1.4)
            ax.plot(s.executed[-1, 0], s.executed[-1, 1], "kx", ms=5)
    for ax in axes[len(found.scenes):]:
        ax.set_visible(False)
    executed = any(s.executed is not None for s in found.scenes)
    fig.suptitle(f"{Path(found.run).name} ({path.name})" + ("; dashed black: executed in the simulator"
                                                            if executed else ""), fontsize=8)
    fig.tight_layout()
    records = [{"spec": s.spec, "template": s.template, "formula": s.formula, "best_rho": s.best_rho,
                "satisfied": s.satisfied, "executed": s.executed is not None, "run": found.run,
                "file": str(path)} for s in found.scenes]
    return Drawn("scenes", save(fig, out, "scenes"), records=records)
