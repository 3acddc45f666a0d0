"""``ablate stl show | rho | sample``: inspect, score and draw specifications."""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from ablate.stl import Always, Atom, Eventually, Formula, Until, parse
from ablate.stl.templates import TEMPLATES, SceneConfig, sample_template


NODE_COLUMNS = 8  # trajectories shown as columns by ablate stl rho --nodes


def register(subs) -> None:
    p = subs.add_parser("stl", help="inspect, score and sample STL specifications")
    stl_subs = p.add_subparsers(dest="stl_command", required=True, metavar="STL_COMMAND")

    show = stl_subs.add_parser("show", help="print the parsed tree and facts about a formula")
    show.add_argument("formula", help='STL text, e.g. "F[0,20] circle(1, 2, 0.5)"')
    show.set_defaults(func=run_show)

    rho = stl_subs.add_parser("rho", help="robustness of trajectories stored in a .npy file")
    rho.add_argument("formula")
    rho.add_argument("trajectories", type=Path, help=".npy of shape (L, d) or (B, L, d)")
    rho.add_argument("--tau", type=float, default=None, help="smooth mode temperature")
    rho.add_argument("--nodes", action="store_true",
                     help="the robustness at t = 0 of every subformula too, one row per node of the tree "
                     f"(the first {NODE_COLUMNS} trajectories as columns)")
    rho.set_defaults(func=run_rho)

    sample = stl_subs.add_parser("sample", help="draw specifications from the templates")
    sample.add_argument("--template", choices=TEMPLATES, default=None, help="default: cycle")
    sample.add_argument("-n", type=int, default=4, help="how many")
    sample.add_argument("--seed", type=int, default=0)
    sample.set_defaults(func=run_sample)


def _label(node: Formula) -> str:
    if isinstance(node, Atom) or not node.children:
        return str(node)
    interval = f"[{node.a},{node.b}]" if isinstance(node, (Eventually, Always, Until)) else ""
    return f"{node.symbol}{interval}"


def tree_lines(node: Formula, indent: int = 0) -> list[str]:
    """An indented outline of the syntax tree, one node per line."""
    lines = ["  " * indent + _label(node)]
    for child in node.children:
        lines += tree_lines(child, indent + 1)
    return lines


def describe(formula: Formula) -> str:
    atoms = list(dict.fromkeys(n for n in formula.walk() if isinstance(n, Atom)))
    ops = Counter(_label(n).split("[")[0] for n in formula.walk() if n.children)
    return "\n".join(
        [
            f"formula: {formula}",
            "tree:",
            *("  " + line for line in tree_lines(formula)),
            f"nodes: {formula.num_nodes}   depth: {formula.depth}   "
            f"horizon needed: {formula.horizon} steps (t = 0 .. {formula.horizon - 1})",
            f"operators: {', '.join(f'{k} x{v}' for k, v in sorted(ops.items())) or 'none'}",
            f"objects ({len(atoms)}): {', '.join(map(str, atoms)) or 'none'}",
        ]
    )


def run_show(args: argparse.Namespace) -> int:
    print(describe(parse(args.formula)))
    return 0


_NPY_MAGIC = b"\x93NUMPY"


def _read_npy(path: Path) -> np.ndarray:
    """The array stored in ``path``; ValueError naming the file for anything unreadable."""
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, not a .npy file")
    try:
        with path.open("rb") as fh:
            magic = fh.read(len(_NPY_MAGIC))
            fh.seek(0)
            array = np.load(fh, allow_pickle=False) if magic == _NPY_MAGIC else None
    except (ValueError, OSError, EOFError) as exc:
        raise ValueError(f"{path}: not a plain .npy array ({_first_line(exc)})") from None
    if array is None:
        what = "a zip archive (.npz?)" if magic.startswith(b"PK") else "not a .npy file"
        raise ValueError(f"{path}: {what}; expected one array saved by numpy.save")
    return array


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def load_trajectories(path: Path) -> np.ndarray:
    """Read a (L, d) or (B, L, d) array of finite real numbers as float64 (B, L, d); a one-line
    ValueError naming the file and the problem for anything else."""
    array = _read_npy(path)
    if array.ndim not in (2, 3):
        raise ValueError(f"{path}: expected a numeric array (L, d) or (B, L, d), got {array.shape}")
    kind = array.dtype.kind
    if kind not in "iuf" or array.dtype.fields is not None:
        raise ValueError(f"{path}: expected real numbers (int or float), got dtype {array.dtype}")
    if 0 in array.shape:
        raise ValueError(f"{path}: empty array of shape {array.shape}: need at least one trajectory, "
                         "one step and one coordinate")
    with np.errstate(over="ignore"):  # float128 beyond float64 becomes inf, refused below
        out = array.astype(np.float64)
    bad = ~np.isfinite(out)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        names = ("trajectory", "step", "coordinate")[3 - array.ndim:]
        where = ", ".join(f"{n} {i}" for n, i in zip(names, first))
        raise ValueError(f"{path}: positions must be finite, found {array[first]} at index {first} "
                         f"({where}); {int(bad.sum())} of {bad.size} values are not finite")
    return out if array.ndim == 3 else out[None]


def run_rho(args: argparse.Namespace) -> int:
    import torch

    formula = parse(args.formula)
    pos = torch.from_numpy(load_trajectories(args.trajectories))
    need = max((n.dim for n in formula.walk() if isinstance(n, Atom)), default=0)
    if pos.shape[2] < need:
        raise ValueError(f"{args.trajectories}: the formula's {need}-D atoms need {need} coordinates "
                         f"per step, the trajectories have {pos.shape[2]} (shape {tuple(pos.shape)})")
    if pos.shape[1] < formula.horizon:
        print(f"note: trace has {pos.shape[1]} steps, the formula looks {formula.horizon} ahead; "
              "windows are clipped at the trace end")
    rho = formula.robustness(pos, tau=args.tau).numpy()
    if args.nodes:
        print(node_table(formula, pos, args.tau))
        print()
    print("trajectory\trho\tverdict")
    for i, value in enumerate(rho):
        print(f"{i}\t{value:.6g}\t{'satisfied' if value > 0 else 'violated'}")
    print(f"satisfied: {int((rho > 0).sum())}/{len(rho)}")
    return 0


def node_table(formula: Formula, pos, tau: float | None = None) -> str:
    """One row per node of ``formula`` (pre-order, indented as ``ablate stl show`` draws the
    tree): its robustness at t = 0 on each of the first :data:`NODE_COLUMNS` trajectories of
    ``pos`` (B, L, d). A child of a temporal operator is scored at t = 0 too, not at the
    times its parent looks at."""
    shown = pos[:NODE_COLUMNS]
    labels, values = [], []

    def visit(node: Formula, depth: int) -> None:
        labels.append("  " * depth + _label(node))
        values.append(node.robustness(shown, tau=tau).numpy())
        for child in node.children:
            visit(child, depth + 1)

    visit(formula, 0)
    head = ["node (robustness at t = 0)", *(f"traj {i}" for i in range(len(shown)))]
    rows = [[label, *(f"{v:.4g}" for v in vals)] for label, vals in zip(labels, values)]
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    line = lambda r: "  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip()  # noqa: E731
    more = f"\n(the first {NODE_COLUMNS} of {pos.shape[0]} trajectories)" if pos.shape[0] > NODE_COLUMNS else ""
    return "\n".join([line(head), line(["-" * w for w in widths]), *map(line, rows)]) + more


def run_sample(args: argparse.Namespace) -> int:
    rng = np.random.default_rng(args.seed)
    scene = SceneConfig()
    for i in range(args.n):
        template = args.template or TEMPLATES[i % len(TEMPLATES)]
        s = sample_template(template, scene, rng)
        print(f"[{template}] start={np.round(s.start, 3).tolist()} nodes={s.formula.num_nodes}")
        print(f"  {s.formula}")
    return 0
