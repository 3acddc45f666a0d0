"""``ablate data``: demonstrations for procedurally generated specifications, in HDF5 shards.

Specification i uses template ``TEMPLATES[i % 4]`` (so each template gets a quarter; with
``template_ratios`` not all equal, a template drawn with those shares from its own stream
``default_rng([seed, i, TEMPLATE_STREAM])``), the
random stream ``default_rng([seed, i])`` for its objects, start states and control inits,
and the validation split iff ``i % 5 == 4`` (20%, and 20% of every template). A shard holds
``shard_size`` consecutive specifications and is solved as one batch, so its bytes depend
only on the settings and the seed: an interrupted run resumes at the first missing shard and
ends with the same dataset as an uninterrupted one. One run at a time writes a folder: it
holds an exclusive ``flock`` on ``.ablate-data.lock`` there (released when the run ends, even
if it is killed), and a second run is refused.

Device (``device=auto|cpu|cuda``; auto: CUDA where torch sees it, else the CPU): where the
batched solver runs, one shard per call; the shards are moved to the CPU only to be written.
It is not a content setting (like ``workers``: a dataset is found and read whatever device
made it), but the bytes follow it: the CPU's arithmetic is reproducible (``device=cpu`` and
``auto`` on a machine without CUDA give the same bytes), CUDA float32 rounds differently, so a
GPU-made shard is as good, not bit-identical. A shard solved on CUDA records ``device: cuda``
among its attrs (CPU shards record nothing, so their bytes are what they always were) and
``dataset.json`` counts the shards of each device (``devices``). On a GPU, shards of 512-1024
specifications (``shard_size=512``) keep it busy; the default (64) stays, since ``shard_size``
decides which specifications share a shard, and so the dataset's settings and bytes.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import multiprocessing
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

import envs
from ablate import folder_lock
from ablate.parent_death import die_with_parent
from ablate.config import ConfigError, apply_overrides, to_dict
from ablate.config_rules import SEED_MAX
from ablate.data.shards import (
    CONFIG,
    MANIFEST,
    SCHEMA_VERSION,
    DatasetError,
    Shard,
    ShardMismatch,
    dataset_shards,
    expected_fields,
    read_json,
    read_shard,
    shard_is_complete,
    shard_path,
    write_json,
    write_shard,
)
from ablate.naming import ablate_home  # noqa: F401  (generate.ablate_home: its callers' name)
from ablate.progress import Counter
from ablate.solver import DEVICES, DeviceError, SolverConfig, resolve_device, solve
from ablate.stl.templates import SEQUENTIAL_WINDOWS, TEMPLATES
from envs.base import Solution

log = logging.getLogger(__name__)
VAL_EVERY = 5  # spec i is in the validation split iff i % VAL_EVERY == VAL_EVERY - 1
LOCK = ".ablate-data.lock"
# smallest allowed value of each setting that counts something (seed: default_rng needs >= 0)
MINIMUM = {"n_specs": 1, "demos_per_spec": 1, "workers": 1, "seed": 0, "shard_size": 1,
           "solver.starts": 1, "solver.inits": 1, "solver.iterations": 1, "solver.check_every": 1,
           "solver.init_knots": 0}
POSITIVE = ("solver.lr", "solver.tau")  # must be > 0
ADDED_LATER = {"init_knots": 0}  # solver field -> the value that reproduces the datasets before it
UNIFORM = [1.0, 1.0, 1.0, 1.0]  # template_ratios of the datasets before the key: spec i is template i % 4
TEMPLATE_STREAM = 1  # the third word of a specification's template stream (non-uniform ratios)


@dataclass
class DataConfig:
    env: str = "linear"
    n_specs: int = 2000
    demos_per_spec: int = 2
    workers: int = 2  # processes; the data do not depend on it
    device: str = "auto"  # where the solver runs: auto (cuda where available, else cpu) | cpu | cuda
    seed: int = 0
    shard_size: int = 64
    out: str = ""  # default: $ABLATE_HOME/data/<env>-n<n_specs>-d<demos>-s<seed>
    early_stop: bool = True  # stop a task once demos_per_spec start states are solved
    solver: SolverConfig = field(default_factory=SolverConfig)
    # relative shares of single, multi, sequential, partial (the reference's: [1, 3, 2, 4])
    template_ratios: list[float] = field(default_factory=lambda: list(UNIFORM))
    sequential_windows: str = "budgeted"  # budgeted | reference (ablate.stl.templates._sequential)

    @property
    def n_shards(self) -> int:
        return -(-self.n_specs // self.shard_size)

    def solver_config(self) -> SolverConfig:
        return replace(self.solver, stop_starts=self.demos_per_spec if self.early_stop else 0)


def check_config(config: DataConfig) -> None:
    """Refuse settings that cannot make a dataset, naming the key, its value and the range."""
    def get(key: str):
        value = config
        for part in key.split("."):
            value = getattr(value, part)
        return value

    for key, low in MINIMUM.items():
        value = get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ConfigError(f"data setting {key}={value!r} is out of range: it must be an integer >= {low}")
    if config.seed > SEED_MAX:
        raise ConfigError(f"data setting seed={config.seed!r} is out of range: it must be an integer from 0 to {SEED_MAX:,}")
    for key in POSITIVE:
        value = get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise ConfigError(f"data setting {key}={value!r} is out of range: it must be a number > 0")
    template_shares(config.template_ratios)
    if config.sequential_windows not in SEQUENTIAL_WINDOWS:
        raise ConfigError(f"data setting sequential_windows={config.sequential_windows!r}: must be one of "
                          f"{', '.join(SEQUENTIAL_WINDOWS)}")
    cls = envs.ENVS.get(config.env)
    if config.sequential_windows != "budgeted" and cls is not None and cls.simulated:
        raise ConfigError(f"data setting sequential_windows={config.sequential_windows}: env {config.env} draws no "
                          "windows (its maze tasks are timed from their demonstrations); use budgeted")
    solver_device(config)


def template_shares(ratios) -> np.ndarray | None:
    """Template probabilities (4,) from ``data.template_ratios``, or None where they are all
    equal (spec i is then template i % 4); anything but 4 finite numbers >= 0, not all 0, is a
    :class:`ConfigError` naming the key."""
    values = list(ratios) if isinstance(ratios, (list, tuple)) else None
    if (values is None or len(values) != len(TEMPLATES)
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v >= 0
                       for v in values) or sum(values) <= 0):
        raise ConfigError(f"data setting template_ratios={ratios!r}: must be {len(TEMPLATES)} numbers >= 0, not all 0 "
                          f"(shares of {', '.join(TEMPLATES)})")
    if len(set(float(v) for v in values)) == 1:
        return None
    return np.asarray(values, dtype=np.float64) / sum(values)


def solver_device(config: DataConfig) -> torch.device:
    """The device ``config.device`` names on this machine; ``cuda`` without CUDA, or a name
    other than auto, cpu and cuda, is a one-line :class:`ConfigError` naming the key."""
    if not isinstance(config.device, str) or config.device not in DEVICES:
        raise ConfigError(f"data setting device={config.device!r}: must be one of {', '.join(DEVICES)}")
    try:
        return resolve_device(config.device, "device")
    except DeviceError as exc:
        raise ConfigError(f"data setting {exc}") from None


def env_defaults(config: DataConfig) -> DataConfig:
    """``config`` with its env's own solver settings (``Env.solver_defaults``) applied."""
    cls = envs.ENVS.get(config.env)
    own = cls.solver_defaults if cls is not None else {}
    return replace(config, solver=replace(config.solver, **own))


def data_config(overrides: list[str]) -> DataConfig:
    """Settings from ``key=value`` overrides: the defaults, then the env's solver settings,
    then the overrides (so ``solver.starts=8`` still wins over the env's)."""
    env = apply_overrides(DataConfig(), [o for o in overrides if o.split("=", 1)[0] == "env"]).env
    return apply_overrides(env_defaults(DataConfig(env=env)), overrides)


def dataset_dir(config: DataConfig) -> Path:
    """``out``, else ``$ABLATE_HOME/data/<env>-n<n>-d<demos>-s<seed>``, with ``-t<r1>.<r2>.<r3>.<r4>``
    for template ratios not all equal and ``-w<windows>`` for windows other than budgeted, so
    datasets of other template settings never share a folder."""
    if config.out:
        return Path(config.out)
    name = f"{config.env}-n{config.n_specs}-d{config.demos_per_spec}-s{config.seed}"
    if template_shares(config.template_ratios) is not None:
        name += "-t" + ".".join(f"{float(v):g}" for v in config.template_ratios)
    if config.sequential_windows != "budgeted":
        name += f"-w{config.sequential_windows}"
    return ablate_home() / "data" / name


def content_settings(config: DataConfig) -> dict:
    """The settings that determine the dataset's content (not workers, the device or the folder)."""
    settings = to_dict(config)
    for key in ("workers", "device", "out"):
        settings.pop(key)
    # Solver fields added after datasets were made are recorded only when they differ from
    # the behaviour those datasets had, so the older datasets keep their settings.
    for key, before in ADDED_LATER.items():
        if settings["solver"][key] == before:
            settings["solver"].pop(key)
    if template_shares(settings["template_ratios"]) is None:  # the same for every list of equal ratios
        settings.pop("template_ratios")
    else:
        settings["template_ratios"] = [float(v) for v in settings["template_ratios"]]
    if settings["sequential_windows"] == "budgeted":
        settings.pop("sequential_windows")
    return settings


def task_env(settings: dict):
    """The env of a dataset's ``settings`` (a :class:`DataConfig` or its content settings),
    its scene drawing sequential windows as ``sequential_windows`` says."""
    get = settings.get if isinstance(settings, dict) else functools.partial(getattr, settings)
    env = envs.make(get("env"))
    windows = get("sequential_windows", "budgeted")
    return env if windows == "budgeted" else replace(env, scene=replace(env.scene, sequential_windows=windows))


def template_of(seed: int, index: int, shares: np.ndarray | None) -> str:
    """Specification ``index``'s template: ``index % 4`` (``shares`` None: uniform), else drawn
    with ``shares`` from the specification's own template stream."""
    if shares is None:
        return TEMPLATES[index % len(TEMPLATES)]
    rng = np.random.default_rng([seed, index, TEMPLATE_STREAM])
    return TEMPLATES[int(rng.choice(len(TEMPLATES), p=shares))]


def sample_tasks(env, seed: int, ids: list[int], ratios=UNIFORM) -> tuple[list, list[np.random.Generator]]:
    """The tasks of specifications ``ids`` of a dataset with ``seed`` (specification i from its
    own stream ``default_rng([seed, i])``, template :func:`template_of` under ``ratios``) and
    those streams after sampling, which the demonstration goes on drawing from."""
    shares = template_shares(ratios)
    rngs = [np.random.default_rng([seed, i]) for i in ids]
    return [env.sample_task(template_of(seed, i, shares), r) for i, r in zip(ids, rngs)], rngs


def own_starts(settings: dict, ids: list[int]) -> dict[int, np.ndarray]:
    """Each specification's own initial state, rebuilt from a dataset's ``settings`` (its
    manifest's: env, seed and template settings): {index: x0 (n,)}. It is the first start
    state the demonstration solver tried, whether or not it solved the specification from there."""
    env = task_env(settings)
    tasks, _ = sample_tasks(env, settings["seed"], list(ids), settings.get("template_ratios", UNIFORM))
    return {i: np.asarray(t.x0, dtype=np.float32) for i, t in zip(ids, tasks)}


def generate_shard(config: DataConfig, index: int) -> Shard:
    """Sample and solve the specifications of shard ``index`` (one batched solve on
    ``config.device``; the solution comes to the CPU here, once, to be written)."""
    env = task_env(config)
    device = solver_device(config)
    first = index * config.shard_size
    ids = list(range(first, min(first + config.shard_size, config.n_specs)))
    tasks, rngs = sample_tasks(env, config.seed, ids, config.template_ratios)
    tasks, sol = env.demonstrate(tasks, rngs, config.solver_config(), functools.partial(solve, device=device))
    S, K = sol.robustness.shape
    feasible = env.feasible(sol.states.flatten(0, 1), sol.controls.flatten(0, 1)).view(S, K).cpu().numpy()
    sol = Solution(*(x.cpu() for x in (sol.x0, sol.controls, sol.states, sol.robustness)))
    rho = np.where(feasible, sol.robustness.numpy(), -np.inf)
    keep = []  # (spec position, start) pairs, best robustness first within each spec
    n_demos = []
    for s in range(len(ids)):
        order = [k for k in np.argsort(-rho[s], kind="stable") if rho[s, k] > 0]
        chosen = order[: config.demos_per_spec]
        keep += [(s, k) for k in chosen]
        n_demos.append(len(chosen))
    spec_pos = np.array([s for s, _ in keep], dtype=np.int64)
    start = np.array([k for _, k in keep], dtype=np.int16)

    def pick(x: torch.Tensor, dtype) -> np.ndarray:
        out = x.numpy()[spec_pos, start] if keep else np.zeros((0, *x.shape[2:]))
        return out.astype(dtype)

    ids_arr = np.array(ids, dtype=np.int64)
    attrs = {"schema_version": SCHEMA_VERSION, "env": config.env, "seed": config.seed,
             "first_spec": first, "n_specs": len(ids),
             "settings": json.dumps(content_settings(config), sort_keys=True)}
    if device.type != "cpu":  # CPU shards: the attrs (and bytes) they always had
        attrs["device"] = device.type
    return Shard(
        attrs=attrs,
        specs={
            "spec_index": ids_arr,
            "formula": np.array([str(t.formula) for t in tasks], dtype=object),
            "template": np.array([TEMPLATES.index(t.template) for t in tasks], dtype=np.int8),
            "split": (ids_arr % VAL_EVERY == VAL_EVERY - 1).astype(np.int8),
            "n_demos": np.array(n_demos, dtype=np.int16),
        },
        demos={
            "spec_index": ids_arr[spec_pos] if keep else np.zeros(0, np.int64),
            "start": start,
            "x0": pick(sol.x0, np.float32),
            "states": pick(sol.states, np.float32),
            "controls": pick(sol.controls, np.float32),
            "robustness": pick(sol.robustness, np.float64),
        },
    )


@contextlib.contextmanager
def single_thread():
    """One torch thread while generating: same numbers whatever the worker count."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _work(job: tuple[DataConfig, Path, int]) -> int:
    config, root, index = job
    with single_thread():
        shard = generate_shard(config, index)
    write_shard(shard_path(root, index), shard)
    return int(shard.attrs["n_specs"])


@contextlib.contextmanager
def dataset_lock(root: Path, wait: bool = False) -> Iterator[Path]:
    """Hold the folder's lock file (an exclusive ``flock``, :mod:`ablate.folder_lock`): refuse
    if another process holds it, or with ``wait`` wait for it (``ablate fit``: two sweep cells
    needing one dataset). The kernel releases the lock if the process dies."""
    path = Path(root) / LOCK
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(folder_lock.hold(
                path, f"{root}: another `ablate data` run is writing this dataset", wait=wait,
                on_wait=lambda: log.info("waiting for another process to finish the dataset %s", root)))
        except folder_lock.FolderBusy as exc:
            raise DatasetError(f"{exc}; wait for it to end (or stop it), then rerun (the lock is released when "
                               "that process exits, even if it is killed, so a leftover lock file never blocks)") from None
        yield path


def _check_settings(root: Path, config: DataConfig) -> None:
    """Refuse to mix settings in one folder: ``config.json``, ``dataset.json`` and the shard
    files there must all be of these settings. Writes nothing."""
    wanted = content_settings(config)
    for path in (root / CONFIG, root / MANIFEST):
        if path.exists():
            have = read_json(path)
            have = have.get("settings", {}) if path.name == MANIFEST and isinstance(have, dict) else have
            if not isinstance(have, dict):
                raise DatasetError(f"{path}: not a settings record; delete the folder or choose another out=")
            diff = sorted(k for k in set(have) | set(wanted) if have.get(k) != wanted.get(k))
            if diff:
                raise DatasetError(
                    f"{root} holds a dataset made with other settings ({', '.join(diff)}), as its "
                    f"{path.name} records; choose another out= or delete the folder"
                )
    names = {shard_path(root, i).name for i in range(config.n_shards)}
    extra = sorted(p.name for p in root.glob("shard-*.h5") if p.name not in names)
    if extra:
        raise DatasetError(
            f"{root} holds {extra[0]}, beyond the {config.n_shards} shards of these settings: another "
            "dataset's; choose another out= or delete the folder"
        )


def _is_complete(root: Path, config: DataConfig) -> bool:
    """True if the folder holds the finished dataset of these settings (read-only check)."""
    if not ((root / MANIFEST).exists() and (root / CONFIG).exists()):
        return False
    _check_settings(root, config)
    return True


def damaged_shards(root: Path) -> list[str]:
    """Why each shard that ``dataset.json`` lists fails to read back (truncated, edited,
    missing: checked against its checksum), one message per shard; [] when all are sound."""
    out = []
    try:
        for _ in dataset_shards(root, read_json(root / MANIFEST)):
            pass
    except ShardMismatch:
        raise
    except DatasetError as exc:  # the first bad shard; after it is made again the next is checked
        out.append(str(exc))
    return out


def run(config: DataConfig, progress: bool = True, wait: bool = False) -> Path:
    """Generate (or finish) the dataset; returns its folder. Idempotent. Another process
    generating the same folder: refused, or with ``wait`` waited for."""
    check_config(config)
    envs.make(config.env)  # fail fast on an unknown env, listing the choices
    root = dataset_dir(config)
    if _is_complete(root, config):  # no lock: a finished dataset may be on read-only storage
        damaged = damaged_shards(root)
        if not damaged:
            log.info("dataset already complete: %s", root)
            return root
        log.warning("%s: %d damaged shard(s), regenerating them: %s", root, len(damaged), damaged[0])
    root.mkdir(parents=True, exist_ok=True)
    with dataset_lock(root, wait):
        _check_settings(root, config)
        settings = content_settings(config)
        if (root / MANIFEST).exists() and damaged_shards(root):  # what was damaged is made again
            (root / MANIFEST).unlink()
        if (root / MANIFEST).exists():  # finished; only its config.json was gone
            write_json(root / CONFIG, settings)
            return root
        # a shard of other settings is refused here, before config.json records these
        todo = [i for i in range(config.n_shards)
                if not shard_is_complete(shard_path(root, i), expected_fields(settings, i))]
        if not (root / CONFIG).exists():
            write_json(root / CONFIG, settings)
        _generate(root, config, todo, progress)
    return root


def _generate(root: Path, config: DataConfig, todo: list[int], progress: bool) -> None:
    """Write the shards ``todo``, then ``dataset.json``."""
    done = config.n_specs - sum(
        min(config.shard_size, config.n_specs - i * config.shard_size) for i in todo
    )
    start = time.perf_counter()
    bar = Counter(config.n_specs, f"ablate data {config.env}", "spec", initial=done, enabled=progress)
    jobs = [(config, root, i) for i in todo]
    if config.workers > 1 and len(jobs) > 1:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(min(config.workers, len(jobs)), initializer=die_with_parent) as pool:
            for n in pool.imap_unordered(_work, jobs):
                bar.update(n)
    else:
        for job in jobs:
            bar.update(_work(job))
    bar.close()
    manifest = build_manifest(root, config, time.perf_counter() - start, len(todo))
    write_json(root / MANIFEST, manifest)
    log.info(format_summary(manifest))


def build_manifest(root: Path, config: DataConfig, seconds: float, generated: int) -> dict:
    """Summary per template and normalisation statistics over the training demos."""
    per_template = {t: {"specs": 0, "solved": 0, "fully_solved": 0, "demos": 0} for t in TEMPLATES}
    sums: dict[str, list] = {"states": [], "controls": []}
    checksums = {}
    devices: dict[str, int] = {}
    for i in range(config.n_shards):
        path = shard_path(root, i)
        shard = read_shard(path, expect=expected_fields(content_settings(config), i))
        checksums[path.name] = shard.sha256
        solved_on = str(shard.attrs.get("device", "cpu"))
        devices[solved_on] = devices.get(solved_on, 0) + 1
        for template, n in zip(shard.specs["template"], shard.specs["n_demos"]):
            row = per_template[TEMPLATES[template]]
            row["specs"] += 1
            row["solved"] += int(n > 0)
            row["fully_solved"] += int(n == config.demos_per_spec)
            row["demos"] += int(n)
        train = (shard.demos["spec_index"] % VAL_EVERY) != VAL_EVERY - 1
        for key in sums:
            x = shard.demos[key][train].astype(np.float64)
            sums[key].append((len(x) * x.shape[1], x.sum((0, 1)), np.square(x).sum((0, 1))))
    stats = {}
    for key, parts in sums.items():
        count = sum(p[0] for p in parts)
        if count == 0:
            raise DatasetError(f"{root}: no training demonstration was solved; nothing to learn from")
        mean = sum(p[1] for p in parts) / count
        var = sum(p[2] for p in parts) / count - mean**2
        stats[key] = {"mean": mean.tolist(), "std": np.sqrt(np.maximum(var, 1e-12)).tolist()}
    return {
        "schema_version": SCHEMA_VERSION,
        "settings": content_settings(config),
        "shards": [shard_path(root, i).name for i in range(config.n_shards)],
        "checksums": checksums,  # sha256 of each shard file, checked on every read
        "devices": dict(sorted(devices.items())),  # shards solved per device (a resumed run may mix)
        "templates": per_template,
        "stats": stats,
        "seconds_last_run": round(seconds, 2),
        "shards_generated_last_run": generated,
    }


def format_summary(manifest: dict) -> str:
    rows = manifest["templates"]
    lines = [f"{'template':<12} {'specs':>7} {'solved':>7} {'rate':>6} {'demos':>7}"]
    for name, r in rows.items():
        rate = r["solved"] / r["specs"] if r["specs"] else 0.0
        lines.append(f"{name:<12} {r['specs']:>7} {r['solved']:>7} {rate:>6.2f} {r['demos']:>7}")
    total = {k: sum(r[k] for r in rows.values()) for k in ("specs", "solved", "demos")}
    lines.append(f"{'all':<12} {total['specs']:>7} {total['solved']:>7} "
                 f"{total['solved'] / max(total['specs'], 1):>6.2f} {total['demos']:>7}")
    lines.append(f"time this run: {manifest['seconds_last_run']:.1f} s "
                 f"({manifest['shards_generated_last_run']} shards generated)")
    return "\n".join(lines)
