"""``ablate fit [key=value ...]`` trains and evaluates; ``ablate eval run=DIR [key=value ...]``."""

from __future__ import annotations

import argparse


def register(subs) -> None:
    p = subs.add_parser("fit", help="train one encoder x backbone pairing, then evaluate it "
                        "(ablate fit encoder=treelstm backbone=flow env=dubins trainer.max_epochs=50)",
                        description="Train one encoder x backbone pairing, then evaluate it. Every key, its "
                        "default, type, allowed values and meaning: ablate config [key=value ...] (the config "
                        "these overrides compose); the choices of each group (encoder, backbone, env, scale, "
                        "model.net): ablate config --groups, or ablate config encoder for their settings.")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE",
                   help="settings as key=value (trainer.max_epochs=50; see ablate config); GROUP=NAME "
                   "selects a group's file (encoder=treelstm: configs/encoder/treelstm.yaml; see "
                   "ablate config --groups)")
    p.add_argument("--from", dest="from_run", default=None, metavar="RUN",
                   help="start from the settings of the run folder RUN (its config.yaml, run.dir included: "
                   "give run.dir=NEW to train them again elsewhere, run.resume=true to continue RUN); "
                   "the overrides after it win")
    p.set_defaults(func=run_fit)
    e = subs.add_parser("eval", help="evaluate a trained run "
                        "(ablate eval run=DIR split=val n_specs=256 samples=1024 ode_steps=10 ood=0) "
                        "or a classical method (ablate eval method=grad env=linear split=val iterations=50); "
                        "with scenes=N, plan N example val specifications of a run instead and write "
                        "scenes.json for ablate report (ablate eval run=DIR scenes=8)",
                        description="Evaluate a trained run, or a classical method. The eval settings are "
                        "the eval.* keys that ablate config lists (with their defaults, types, allowed values "
                        "and meaning), written without eval. (n_specs=256, ode_steps=10; split=val is short "
                        "for splits=[val]); a classical method also takes env, seed, data.* and its own "
                        "settings (iterations=50).")
    e.add_argument("overrides", nargs="*", metavar="KEY=VALUE",
                   help="run=DIR or method=NAME, then settings as key=value (the eval.* keys of "
                   "ablate config, without eval.; scenes=N: only the example scenes, no results file)")
    e.set_defaults(func=run_eval)


def run_fit(args: argparse.Namespace) -> int:
    from ablate.data.shards import read_json
    from ablate.rates import with_interval
    from ablate.fit import fit

    overrides = from_run(args.from_run, args.overrides) if args.from_run else args.overrides
    folder = fit(overrides)
    if folder is None:  # a DDP worker process: rank 0 reports
        return 0
    metrics = read_json(folder / "results.json")["metrics"]
    for split, m in metrics.items():
        paper = m.get("satisfaction_paper")
        print(f"{split}: satisfaction {with_interval(m['satisfaction'], m['n_specs'])} over {m['n_specs']} specs "
              f"(predicted states {with_interval(m['satisfaction_predicted_states'], m['n_specs'])}"
              + (f"; the paper's score {with_interval(paper, m['n_specs'])}" if paper is not None else "")
              + "; 95% Wilson intervals)")
    print(f"run: {folder}")
    return 0


def from_run(folder: str, overrides: list[str]) -> list[str]:
    """The overrides that compose the settings of the run ``folder`` again, then ``overrides``:
    its group and preset choices, then each key whose saved value differs from what those
    choices give now. A group or preset that ``overrides`` choose anew drops the saved keys it
    decides (another encoder: none of the old encoder's keys); new data or env settings drop
    the saved dataset (data.path); a saved key no longer known is left out, with a note."""
    from pathlib import Path

    from omegaconf import OmegaConf

    from ablate.cli.config import leaves, show
    from ablate.config import GROUPS, PRESETS, compose

    path = Path(folder) / "config.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"--from {folder}: no config.yaml there; is it a run folder of ablate fit?")
    try:
        saved = OmegaConf.load(path)
        choices = {g: str(saved[g].name) for g in GROUPS} | {p: str(saved[p]) for p in PRESETS}
    except Exception as exc:  # noqa: BLE001 (unreadable YAML, or not a run's config)
        raise ValueError(f"{path}: not the config of an ablate fit run ({str(exc).splitlines()[0]})") from None
    keys = {o.split("=", 1)[0] for o in overrides}
    chosen_anew = {k for k in keys if k in choices}
    now = dict(leaves(compose([f"{k}={v}" for k, v in choices.items()])))
    drop = {f"{g}.name" for g in GROUPS} | set(PRESETS) | {"run.resume", "run.overwrite"}
    if any(k.startswith(("data.", "env")) for k in keys):
        drop.add("data.path")
    out = [f"{k}={v}" for k, v in choices.items() if k not in chosen_anew]
    for key, value in leaves(saved):
        if key in drop or key.split(".", 1)[0] in chosen_anew:
            continue
        if key not in now:
            print(f"note: {path}: {key} is no longer a setting; left out")
        elif show(value) != show(now[key]):
            out.append(f"{key}={show(value)}")
    return [*out, *overrides]


def run_eval(args: argparse.Namespace) -> int:
    from ablate.evaluate import result_tag
    from ablate.fit import evaluate_run
    from ablate.method_eval import evaluate_method
    from ablate.rates import with_interval

    picks = [o for o in args.overrides if o.startswith(("run=", "method="))]
    if len(picks) != 1:
        raise ValueError("ablate eval needs exactly one of run=<run folder> or method=<name>")
    rest = [o for o in args.overrides if o != picks[0]]
    key, value = picks[0].split("=", 1)
    scenes = [o for o in rest if o.startswith("scenes=")]
    if scenes:  # not an eval key: parsed off here, before the eval settings are checked
        return _run_scenes(key, value, scenes[-1].split("=", 1)[1], [o for o in rest if o not in scenes])
    tag = result_tag(rest)
    if key == "run" and not rest and _fit_eval_unfinished(value):
        tag = ""  # the fit's own evaluation, cut short: go on with it (eval.partial.json), not another
        print(f"continuing the fit's own evaluation of {value} (results.json)", flush=True)
    if key == "run":
        folder, summary = value, evaluate_run(value, overrides=rest, tag=tag)
    else:
        folder, summary = evaluate_method(value, rest, tag=tag)
    settings = " ".join(rest) or "the run's eval settings" if key == "run" else " ".join(rest) or "defaults"
    for split, m in summary.items():
        print(f"{split}: satisfaction {with_interval(m['satisfaction'], m['n_specs'])} (95% Wilson) over "
              f"{m['n_specs']} specs with {settings}; {_seconds(m)}")
    print(f"results: {folder}")
    return 0


def _seconds(m: dict) -> str:
    """A split's runtime in one figure, the progress line's: mean seconds a specification of the
    whole evaluation, planning alone in brackets (results from before ``seconds_total_mean``
    give planning only)."""
    if m.get("seconds_total_mean") is None:
        return f"planning {m['seconds_median']:.3f} s/spec median"
    return f"{m['seconds_total_mean']:.3f} s/spec (planning {m['seconds_median']:.3f} median)"


def _fit_eval_unfinished(folder: str) -> bool:
    """True where a run's fit was stopped in its closing evaluation: no ``results.json``,
    its progress in ``eval.partial.json``."""
    from pathlib import Path

    from ablate.eval_resume import partial_path

    return not (Path(folder) / "results.json").exists() and partial_path(Path(folder)).exists()


def _run_scenes(key: str, value: str, count: str, rest: list[str]) -> int:
    """``ablate eval run=DIR scenes=N [key=value ...]``: the example scenes file only."""
    from ablate.scenes import parse_count, write_scenes

    if key != "run":
        raise ValueError("scenes=N plans example scenes of a trained run: ablate eval run=DIR scenes=8")
    path = write_scenes(value, parse_count(count), rest)
    print(f"scenes: {path}")
    return 0


def register_compare(subs) -> None:
    p = subs.add_parser("compare", help="several methods on the same specifications, one table "
                        "(ablate compare sweeps/compare/baselines_linear.yaml)")
    p.add_argument("file", help="comparison file (YAML): shared fit/eval settings and the methods")
    p.set_defaults(func=run_compare)


def run_compare(args: argparse.Namespace) -> int:
    from ablate.compare import compare

    table = compare(args.file)
    print(table.read_text(), end="")
    print(f"table: {table}")
    return 0


def register_plan(subs) -> None:
    p = subs.add_parser("plan", help='plan for a typed specification and draw it '
                        '(ablate plan "F[0,40] circle(2, 2, 0.6)" run=DIR x0=[-3,-3])')
    p.add_argument("formula", help="STL text")
    p.add_argument("overrides", nargs="*", help="run=DIR x0=[x,y] samples=N ode_steps=N (default: the run's eval settings) show=8 out=PNG")
    p.set_defaults(func=run_plan)


def run_plan(args: argparse.Namespace) -> int:
    from ablate.config import apply_overrides
    from ablate.plan import PlanConfig, plan

    out, best, what, seconds = plan(args.formula, apply_overrides(PlanConfig(), args.overrides))
    print(f"{what} {best:.4f} ({'satisfied' if best > 0 else 'violated'}); run loaded in {seconds['load']:.2f} s, "
          f"planned in {seconds['plan']:.2f} s; wrote {out}")
    return 0
