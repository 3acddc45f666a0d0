"""The evaluation protocol, scored honestly.

For each specification: sample ``samples`` plans in one batch, roll their controls through the
env's dynamics, score every rollout with exact robustness, keep the best. A specification is
satisfied if its best rollout has robustness > 0. The reference scored the model's predicted
states instead, by its own smooth robustness: both that (the paper's score,
:mod:`ablate.paper_score`) and the exact robustness of the predicted states are reported
beside ours. The formula each method is given is the dataset's, optionally with OOD copies and
shuffled operands drawn from streams of the specification alone (:func:`eval_formula`).
Runtime per specification runs from featurising the formula to the last exact score (the GPU
is synchronised before reading the clock).

Simulated envs (mazes: ``env.simulated``) have no batched torch dynamics: the plan with the
best predicted-states robustness is selected (as the paper does) and executed in the
simulator (``env.execute``); ``satisfied`` is then the executed plan's, and the time to
execute it is not counted as planning time.
"""

from __future__ import annotations

import re
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ablate.data.shards import write_csv, write_json
from ablate.eval_resume import EvalProgress, partial_path
from ablate.plan_quality import plan_quality, summarize_quality, wall_shares
from ablate.progress import tracked
from ablate.stl import parse, robustness
from ablate.stl.robustness import finite_or_lowest
from ablate.paper_score import paper_scores, reference_tau
from ablate.stl.augment import augment, shuffle_operands
from ablate.stl.templates import TEMPLATES
from envs.maze_specs import MazeEnv

SPLITS = {"train": 0, "val": 1}


@dataclass
class EvalSpec:
    index: int
    formula: str
    template: int
    split: str
    x0: np.ndarray  # (n,) initial state: the spec's first demonstration's (eval.specs=all: its own start)


def eval_specs(specs: dict, demos: dict, split: str, n: int, starts=None) -> list[EvalSpec]:
    """The first ``n`` specifications of ``split`` that have a demonstration, each from its
    first demonstration's initial state; with ``starts`` (a function: indices -> {index: x0
    (n,)}), the first ``n`` of ``split`` solved or not, each from ``starts``' state."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {sorted(SPLITS)}, got {split!r}")
    first_demo = {}
    for row, index in enumerate(demos["spec_index"].tolist()):
        first_demo.setdefault(index, row)
    chosen = [j for j, index in enumerate(specs["spec_index"].tolist())
              if specs["split"][j] == SPLITS[split] and (starts is not None or index in first_demo)][:n]
    indices = [int(specs["spec_index"][j]) for j in chosen]
    x0 = starts(indices) if starts is not None else {i: demos["x0"][first_demo[i]] for i in indices}
    return [EvalSpec(i, str(specs["formula"][j]), int(specs["template"][j]), split, x0[i])
            for i, j in zip(indices, chosen)]


def eval_items(settings, manifest: dict, specs: dict, demos: dict, n: int | None = None) -> list[EvalSpec]:
    """The specifications an evaluation with ``settings`` (a config's ``eval``) scores, split
    by split, ``n`` (default ``eval.n_specs``) of each. ``eval.specs=solved``: those with a
    demonstration, from its initial state. ``all``: every specification, from its own initial
    state, rebuilt from the dataset's seed (:func:`ablate.data.generate.own_starts`) and
    checked against the demonstrations that started there (those of the evaluated
    specifications and of the first ``PROBES`` that have one, so the check is never empty),
    so a classical planner is not scored only where the data generator's solver (gradient
    descent, like Grad) succeeded."""
    from ablate.data.generate import own_starts

    def rebuilt(indices: list[int]) -> dict[int, np.ndarray]:
        return checked_starts(own_starts(manifest["settings"], indices), demos)

    every = settings.get("specs", "solved") == "all"
    if every:  # once, before any split: the probes, so the check never rests on the evaluated specs alone
        probes = np.unique(demos["spec_index"][demos["start"] == 0])[:PROBES].tolist()
        if not probes:
            raise StartsMismatch("no demonstration of the dataset began at its task's own start, so rebuilt "
                                 "initial states cannot be checked; use eval.specs=solved")
        rebuilt(probes)
    n = settings.n_specs if n is None else n
    return [it for split in settings.splits
            for it in eval_specs(specs, demos, split, n, rebuilt if every else None)]


PROBES = 8  # specifications with a demonstration from their own start, rebuilt too as a check


class StartsMismatch(ValueError):
    """Rebuilt initial states that differ from the dataset's own."""


def checked_starts(starts: dict[int, np.ndarray], demos: dict) -> dict[int, np.ndarray]:
    """``starts`` unchanged, after checking them against every demonstration of theirs that
    began at the task's own start (``start`` 0); a dataset made by other task-sampling code
    is refused, never evaluated from states it did not have."""
    mine = np.fromiter(starts, dtype=np.int64, count=len(starts))
    for row in np.flatnonzero((demos["start"] == 0) & np.isin(demos["spec_index"], mine)):
        index = int(demos["spec_index"][row])
        if not np.allclose(starts[index], demos["x0"][row], atol=1e-5):
            raise StartsMismatch(f"specification {index}: its rebuilt initial state {starts[index].tolist()} is "
                                 f"not the dataset's {demos['x0'][row].tolist()}; the dataset was made by other "
                                 "task-sampling code, so eval.specs=all cannot rebuild its states (regenerate "
                                 "it with `ablate data`, or use eval.specs=solved)")
    return starts


def recorded_settings(settings: dict) -> dict:
    """Eval settings as results and progress files record them: ``specs`` and ``rank`` only
    where they are not the defaults ``solved`` and ``robustness`` (results written before the
    keys existed keep their key)."""
    defaults = {"specs": "solved", "rank": "robustness"}
    return {k: v for k, v in settings.items() if not (k in defaults and v == defaults[k])}


@dataclass
class Ranked:
    """K plans of one formula, scored as the protocol scores them.

    planned: (K, T+1, n) the states scored: the rollout of the controls, or on simulated envs
    (no batched dynamics) the predicted states; rho: (K,) their exact robustness; order: (K,)
    best first, non-finite last (ties keep the sample order)."""

    planned: torch.Tensor
    rho: torch.Tensor
    order: torch.Tensor

    @property
    def best(self) -> int:
        return int(self.order[0])


def rank_plans(formula, env, x0: torch.Tensor, controls: torch.Tensor, predicted: torch.Tensor,
               rank: str = "robustness") -> Ranked:
    """Score K plans: controls (K, T, m), predicted (K, T+1, n), x0 (n,). The one place plans
    are scored (``ablate eval``, ``ablate plan``, the example scenes). ``rank="feasible"``
    (mazes): plans whose own states satisfy first, then fewer planned positions in walls, then
    robustness (:func:`feasible_order`)."""
    with torch.no_grad():
        planned = predicted if env.simulated else env.rollout(x0[None].expand(len(controls), -1), controls)
        rho = robustness(formula, env.positions(planned))
        order = torch.argsort(finite_or_lowest(rho), descending=True, stable=True)
        if rank == "feasible":
            order = feasible_order(env, planned, rho, order)
    return Ranked(planned, rho, order)


def feasible_order(env, planned: torch.Tensor, rho: torch.Tensor, order: torch.Tensor) -> torch.Tensor:
    """``order`` (K,), the plans by robustness, re-sorted (stably) by the share of each plan's
    positions (planned (K, T+1, n)) inside the maze's walls, then by whether its robustness
    rho (K,) is > 0: a satisfying plan with the fewest positions in walls comes first."""
    if not isinstance(env, MazeEnv):
        raise ValueError(f"eval.rank=feasible needs a maze's walls; env {env.name} has none")
    share = wall_shares(env.grid, env.positions(planned)).to(order.device)
    order = order[torch.argsort(share[order], stable=True)]
    return order[torch.argsort((rho[order] > 0).to(torch.int8), descending=True, stable=True)]


def best_score(formula, env, x0: torch.Tensor, controls: torch.Tensor, predicted: torch.Tensor,
               ranked: Ranked) -> tuple[float, torch.Tensor | None]:
    """The robustness that decides satisfaction and, on simulated envs, the executed states
    (T+1, n) of the best plan (run in the simulator; else None and the best rollout's score)."""
    if not env.simulated:
        return ranked.rho[ranked.best].item(), None
    executed = env.execute(x0, predicted[ranked.best], controls[ranked.best])
    return robustness(formula, env.positions(executed[None])).item(), executed


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


FORMULA_STREAMS = {"ood": 1, "shuffle": 2}  # one random stream per variant kind, per specification


def formula_rng(kind: str, item: EvalSpec, formula_seed: int, k: int = 0) -> np.random.Generator:
    """The stream a variant of ``item``'s formula is drawn from: a function of the
    specification (its index and text), ``k`` and the eval's ``formula_seed`` only, so every
    run (any training seed, encoder or method) evaluated with these settings sees the same
    variant."""
    import hashlib

    words = np.frombuffer(hashlib.sha256(item.formula.encode()).digest()[:16], dtype=np.uint32).tolist()
    return np.random.default_rng([formula_seed, FORMULA_STREAMS[kind], k, item.index, *words])


def eval_formula(item: EvalSpec, ood: int = 0, shuffle: bool = False, formula_seed: int = 0):
    """The formula a method is given for ``item``: its text parsed, then with ``ood`` > 0 every
    &/| node given 1..ood copies of its operands (:func:`ablate.stl.augment.augment`), then with
    ``shuffle`` every &/| node's operands permuted (the reference's validation order: it
    shuffles after its OOD copies); meaning and exact robustness unchanged."""
    formula = parse(item.formula)
    if ood:
        formula = augment(formula, ood, formula_rng("ood", item, formula_seed, ood))
    if shuffle:
        formula = shuffle_operands(formula, formula_rng("shuffle", item, formula_seed))
    return formula


def formula_settings(settings) -> dict:
    """:func:`evaluate`'s formula, ranking and paper-score keywords from an ``eval`` config
    section (keys a run made before them lacks get their defaults)."""
    return {"shuffle": bool(settings.get("shuffle_operands", False)),
            "formula_seed": int(settings.get("formula_seed", 0)), "paper_tau": settings.get("paper_tau"),
            "rank": str(settings.get("rank", "robustness"))}


def evaluate(method, env, items: list[EvalSpec], ood: int = 0, seed: int = 0,
             progress: bool = True, resume: EvalProgress | None = None, *, shuffle: bool = False,
             formula_seed: int = 0, paper_tau: float | None = None, rank: str = "robustness") -> list[dict]:
    """One row per specification: best exact robustness of the rollouts of ``method``'s
    controls (:class:`ablate.methods.Method`), of its predicted states, satisfaction of each,
    the paper's score (``best_rho_paper``: the reference's smooth robustness, best of the
    predicted states, of the original formula, :mod:`ablate.paper_score`; temperature
    ``paper_tau`` or the reference's for the env), and seconds from featurising the formula to
    the last exact score (``seconds``: planning and ranking) and to the row's end
    (``seconds_total``: also executing the best, its plan quality and the paper's score; what
    the progress line's rate counts). ``seed`` drives the sampling; the formulas (:func:`eval_formula`)
    depend on ``formula_seed`` only; ``rank`` chooses the plan executed (:func:`rank_plans`).
    With ``resume``, rows saved by an interrupted run with the same settings are reused and
    progress is saved as it goes."""
    device = method.device
    generator = torch.Generator(device=device).manual_seed(seed)
    tau = reference_tau(env, paper_tau)
    rows = resume.load(generator) if resume else []  # its key names these items
    for item in tracked(items[len(rows):], len(items) - len(rows), f"eval {method.name}", "spec",
                        enabled=progress):
        begun = time.perf_counter()  # seconds_total: all of this specification's evaluation
        formula = eval_formula(item, ood, shuffle, formula_seed)
        _sync(device)
        start = time.perf_counter()
        x0 = torch.as_tensor(item.x0, dtype=torch.float32, device=device)
        plans = method.plan(formula, x0, generator, also_keep=_best_of_other_scores(formula, item, env, tau, rank))
        ranked = rank_plans(formula, env, x0, plans.controls, plans.predicted, rank)  # a NaN sample never wins
        with torch.no_grad():
            rho_pred = ranked.rho if env.simulated else robustness(formula, env.positions(plans.predicted))
            best_pred = rho_pred[finite_or_lowest(rho_pred).argmax()].item()
        _sync(device)
        seconds = time.perf_counter() - start  # simulated envs: executing the best is not planning time
        best, executed = best_score(formula, env, x0, plans.controls, plans.predicted, ranked)
        executed = ranked.planned[ranked.best] if executed is None else executed  # the rollout off the mazes
        best_paper = None  # an env the reference does not have, and no eval.paper_tau: not scored
        if tau is not None:
            paper = paper_scores(parse(item.formula), env, plans.predicted, tau)
            best_paper = paper[finite_or_lowest(paper).argmax()].item()
        rows.append({
            "spec": item.index, "split": item.split, "template": TEMPLATES[item.template],
            "nodes": formula.num_nodes, "ood": ood, "best_rho": best, "satisfied": best > 0,
            "best_rho_predicted": best_pred, "satisfied_predicted": best_pred > 0,
            "best_rho_paper": best_paper, "satisfied_paper": None if best_paper is None else best_paper > 0,
            "seconds": seconds, "solver_iterations": plans.solver_iterations,
            **plan_quality(env, formula, plans.predicted[ranked.best], executed),  # the plan that decided
        })
        rows[-1]["seconds_total"] = time.perf_counter() - begun  # what the progress line's rate counts
        if resume:
            resume.save(rows, generator)
    return rows


def _best_of_other_scores(formula, item: EvalSpec, env, tau: float | None, rank: str = "robustness"):
    """For a method drawing its plans in pieces: of a piece (controls (k, T, m), predicted
    (k, T+1, n)), the plans best by the scores recorded beside the ranking's (the predicted
    states' robustness, the paper's score) and the first by ``rank``, so each maximum is the
    whole set's."""
    def keep(controls: torch.Tensor, predicted: torch.Tensor) -> list[int]:
        with torch.no_grad():
            out = [] if env.simulated else [int(finite_or_lowest(robustness(formula, env.positions(predicted))).argmax())]
            if rank != "robustness":
                out.append(rank_plans(formula, env, torch.as_tensor(item.x0, dtype=torch.float32, device=controls.device),
                                      controls, predicted, rank).best)
            if tau is not None:
                out.append(int(finite_or_lowest(paper_scores(parse(item.formula), env, predicted, tau)).argmax()))
        return out
    return keep


def _rate(flags: list) -> float | None:
    """The share of true flags; None where any is None (not scored)."""
    return None if any(f is None for f in flags) else float(np.mean(flags))


def _mean_or_none(values: list) -> float | None:
    """The mean; None where any value is missing (rows from before the figure was recorded)."""
    return None if any(v is None for v in values) else statistics.fmean(values)


def summarize(rows: list[dict]) -> dict:
    """Satisfaction rates (overall and per template) and runtimes, per split."""
    out = {}
    for split in sorted({r["split"] for r in rows}):
        part = [r for r in rows if r["split"] == split]
        seconds = [r["seconds"] for r in part]
        out[split] = {
            "n_specs": len(part),
            "satisfaction": float(np.mean([r["satisfied"] for r in part])),
            "satisfaction_predicted_states": float(np.mean([r["satisfied_predicted"] for r in part])),
            # the reference's score (best of K by its smooth robustness of the predicted states)
            "satisfaction_paper": _rate([r.get("satisfied_paper") for r in part]),
            "per_template": {
                t: float(np.mean([r["satisfied"] for r in part if r["template"] == t]))
                for t in TEMPLATES if any(r["template"] == t for r in part)
            },
            "per_template_paper": {
                t: _rate([r.get("satisfied_paper") for r in part if r["template"] == t])
                for t in TEMPLATES if any(r["template"] == t for r in part)
            },
            "seconds_median": statistics.median(seconds),
            "seconds_mean": statistics.fmean(seconds),
            # planning, scoring, executing and the paper's score: the progress line's s/spec
            "seconds_total_mean": _mean_or_none([r.get("seconds_total") for r in part]),
        }
        steps = [r["solver_iterations"] for r in part if r.get("solver_iterations") is not None]
        out[split]["solver_iterations_median"] = statistics.median(steps) if steps else None  # Grad, refinement
        out[split]["solver_iterations_mean"] = statistics.fmean(steps) if steps else None
        out[split].update(summarize_quality(part))  # plan quality: ablate/plan_quality.py
    return out


def result_tag(overrides: list[str]) -> str:
    """A file-name-safe tag for results of these eval settings (folders and paths left out),
    distinct for distinct settings: ``["split=val", "ode_steps=100"]`` ->
    ``"-splitval-ode_steps100"``; none -> ``"-eval"``.

    One part per override, joined by ``-``. Characters other than ``a-z0-9._`` are written
    ``~xx`` (their UTF-8 bytes in hex), so no part holds a ``-``. An override keeps the readable
    ``keyvalue`` form when its key can be read back: the key is letters, ``_`` and ``.`` and
    the value starts with a digit or an escaped character (``refine_lr=1e-3`` ->
    ``refine_lr1e~2d3``, ``refine_stop_rho=-0.5`` -> ``refine_stop_rho~2d0.5``), or the key is
    ``split``, ``env`` or ``specs`` and the value is letters, ``_`` and ``.`` (``splitval``). Any other
    override is ``~`` and the whole override escaped (``precision=bf16`` ->
    ``~precision~3dbf16``). A tag over 200 characters is cut to 180 and ends in ``--`` and 16
    hex digits of a SHA-256 of the overrides, so file names stay well under 255 bytes."""
    import hashlib

    safe = set("abcdefghijklmnopqrstuvwxyz0123456789._")
    key_chars = safe - set("0123456789")

    def escape(text: str) -> str:
        return "".join(c if c in safe else "".join(f"~{b:02x}" for b in c.encode("utf-8", "surrogatepass"))
                       for c in text)

    def part(item: str) -> str:
        key, sep, value = item.partition("=")
        value = escape(value)
        if sep and key in ("env", "split", "specs") and set(value) <= key_chars:  # no other part is all key_chars
            return key + value
        if sep and re.fullmatch(r"[a-z_.]+", key) and value and value[0] not in key_chars:
            return key + value  # the key ends where the first digit or ~ starts
        return "~" + escape(item)

    kept = [o for o in overrides if not o.startswith(("run.", "data.path="))]
    if not kept:
        return "-eval"
    tag = "-" + "-".join(part(o) for o in kept)
    if len(tag) > 200:  # short tags never hold "--"
        text = "".join(f"{len(o)}:{o}" for o in kept).encode("utf-8", "surrogatepass")
        tag = tag[:180] + "--" + hashlib.sha256(text).hexdigest()[:16]
    return tag


def progress_for(folder: Path, tag: str, settings: dict, method, items: list[EvalSpec],
                 model: torch.nn.Module | None = None) -> EvalProgress:
    """Where the evaluation of ``items`` under ``settings`` keeps its progress, keyed by both
    and by a digest of ``model``'s weights (a run trained further is not mixed with its past)."""
    key = {"eval": settings, "method": method.name, "specs": [[it.split, it.index] for it in items]}
    if model is not None:
        key["weights"] = weights_digest(model)
    return EvalProgress(partial_path(folder, tag), key)


def weights_digest(model: torch.nn.Module) -> str:
    """SHA-256 of a model's state dict (names, dtypes, shapes and values), in hex."""
    import hashlib

    digest = hashlib.sha256()
    for name, tensor in model.state_dict().items():
        digest.update(f"{name}:{tensor.dtype}:{tuple(tensor.shape)};".encode())
        digest.update(tensor.detach().cpu().contiguous().view(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


def write_results(folder: Path, rows: list[dict], summary: dict, settings: dict, tag: str = "",
                  weights: dict | None = None, model: dict | None = None) -> Path:
    """``results{tag}.json`` (summary, settings and, for a trained run, ``weights``: the
    checkpoint scored, and ``model``: its parameter counts, :func:`parameter_counts`) and
    ``eval{tag}.csv`` (one row per spec), both written atomically."""
    folder = Path(folder)
    write_csv(folder / f"eval{tag}.csv", list(rows[0]), rows)
    path = folder / f"results{tag}.json"
    extra = {**({"weights": weights} if weights else {}), **({"model": model} if model else {})}
    write_json(path, {"eval": settings, "metrics": summary, **extra})
    return path


def parameter_counts(planner: torch.nn.Module) -> dict:
    """``encoder_parameters`` (the formula encoder's, frozen ones included) and
    ``planner_parameters`` (everything: encoder, backbone network, initial-state MLP)."""
    return {"encoder_parameters": sum(p.numel() for p in planner.encoder.parameters()),
            "planner_parameters": sum(p.numel() for p in planner.parameters())}
