"""``ablate report``: gather a runs root, write the tidy table, the figures and ``report.md``.

Output folder (default ``<runs root>/../report``)::

    table.csv            the tidy table (reports.gather.COLUMNS); table.parquet too with pyarrow
    figures/<name>.pdf   and .png, one per figure (reports.figures)
    report.md            figures, their data as tables, the paper's numbers beside ours, and
                         what is not run yet
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ablate.naming import ablate_home
from reports import figures, tables
from reports.figures import Drawn
from reports.gather import gather, write_table
from reports.io import write_text

SECTIONS = {  # figure -> (title, what it shows, table of its records)
    "main_comparison": ("Main comparison", ("Val satisfaction and median runtime per specification, per "
                        "environment and method (paper Fig. 2); black ticks: the paper's numbers."),
                        tables.main_table),
    "encoders": ("Encoders", "Train vs val satisfaction per encoder, grouped by backbone.", tables.encoders_table),
    "templates": ("Templates", ("Val satisfaction per template: I single, II multi, III sequential, "
                  "IV partial order."), tables.templates_table),
    "ode_steps": ("ODE steps", ("Satisfaction against sampling steps (val solid, train dashed); crosses: "
                  "the paper's Dubins TeLoGraF (train 0.97 / val 0.45 at 100 steps, 0.94 / 0.34 at 2)."),
                  tables.ode_table),
    "ood": ("Out-of-distribution specifications", ("Val satisfaction against the mean number of nodes per "
            "specification; points are OOD k values (k deep copies of random and/or children)."), tables.ood_table),
    "scenes": ("Example scenes", ("Val specifications of one trained run with their best planned trajectories "
               "(goals green, obstacles red; mazes: the executed path dashed black), from the run's "
               "`scenes*.json` (made by `ablate eval run=DIR scenes=8`; the report plans nothing)."),
               tables.scenes_table),
}


@dataclass
class Built:
    root: Path
    out: Path
    table: list[Path]  # table.csv (and table.parquet)
    report: Path
    figures: list[Drawn]
    n_results: int
    problems: list[str] = field(default_factory=list)  # unreadable results files


def default_root() -> Path:
    return ablate_home() / "runs"


def build(root: Path | None = None, out: Path | None = None, scenes_file: Path | None = None,
          scenes: bool = True) -> Built:
    """Everything under ``root`` (default ``$ABLATE_HOME/runs``) into ``out``. The example
    scenes are drawn from ``scenes_file`` (a scenes file or a run folder), else from the newest
    ``scenes*.json`` under ``root`` (:func:`reports.figures.scenes`); ``scenes=False`` skips them."""
    root = Path(root) if root else default_root()
    gathered = gather(root)
    out = Path(out) if out else root.resolve().parent / "report"
    if scenes_file and not Path(scenes_file).exists():
        raise FileNotFoundError(f"{scenes_file}: no such scenes file or run folder (--scenes)")
    table = write_table(gathered.rows, out)
    folder = out / "figures"
    drawn = [draw(gathered.rows, folder) for draw in figures.FIGURES.values()]
    if scenes:
        drawn.append(figures.scenes(root, folder, scenes_file))
    else:
        drawn.append(Drawn("scenes", None, "not drawn (--no-scenes)"))
    built = Built(root, out, table, out / "report.md", drawn, len(gathered.files), gathered.problems)
    write_text(built.report, render(built, gathered.rows))
    return built


def render(built: Built, rows: list[dict]) -> str:
    """The text of ``report.md``."""
    from reports.views import main

    headline = main(rows)
    parts = [
        "# ablate report\n",
        (f"{built.n_results} results files under `{built.root}`; every number is in "
         f"[`{built.table[0].name}`]({built.table[0].name}) (one row per results file, split and metric). "
         "Paper numbers are TeLoGraF (ICML 2025) Fig. 2: val satisfaction / seconds per specification on "
         "a GPU; ours are from the machines these runs ran on. Repeats of a method (seeds, repeated "
         "evaluations) are averaged, but a run evaluated with several sample counts counts with its "
         "largest; the main comparison and the templates use OOD-free results at 10 and 100 ODE steps.\n"),
    ]
    for d in built.figures:
        title, about, table = SECTIONS[d.name]
        parts.append(f"## {title}\n\n{about}\n")
        if d.paths is None:
            parts.append(f"*Not drawn: {d.reason}.*\n")
            continue
        pdf, png = (p.relative_to(built.out).as_posix() for p in d.paths)
        parts.append(f"![{title}]({png})\n\n[PDF]({pdf})\n\n{table(d.records)}")
        if d.name == "main_comparison":
            parts.append(f"### Against the paper\n\nOurs in bold, then the paper's (val satisfaction / s).\n\n"
                         f"{tables.paper_matrix(d.records)}")
    parts.append("## Not yet run\n")
    missing = tables.missing_cells(headline)
    parts.append("Paper cells (env: method) without a val result here:\n\n"
                 + ("".join(f"- {m}\n" for m in missing) if missing else "- none\n"))
    skipped = [d for d in built.figures if d.paths is None]
    parts.append("\nFigures not drawn:\n\n"
                 + ("".join(f"- {d.name}: {d.reason}\n" for d in skipped) if skipped else "- none\n"))
    if built.problems:
        parts.append("\nResults files that could not be read:\n\n" + "".join(f"- {p}\n" for p in built.problems))
    return "\n".join(parts)
