"""Distil the MPPI controller into the AntMaze MLP policy (``envs/ant_control/policy.npz``) by DAgger.

    python tools/train_ant_policy.py collect [--minutes 60] [--seed 0] [--out envs/ant_control/policy.npz]
    python tools/train_ant_policy.py refit DATASET.npz [--final-grad-steps 60000]
    python tools/train_ant_policy.py retune WEIGHTS.npz --gains 1 1.2 [--policy-lookahead 2.5] [--guard-up 0.9]

A tool, like ``bench/``: nothing imports it, and it is not part of any package (it writes its
files atomically through ``ablate.data.shards``, which ``envs`` may not import). It uses one
CPU thread (run it with ``OMP_NUM_THREADS=1``). ``python tools/train_ant_policy.py MODE -h``
lists each mode's options. Every file is plain arrays (``np.savez``; read back with
``allow_pickle=False``), written to a temporary file beside it and renamed into place.

Modes (one function each):

- ``collect`` (:func:`collect`): DAgger. Round 0 runs MPPI alone (beta = 1); round r >= 1
  executes, at each step, MPPI's action with probability beta_r = 0.5^r and the current
  policy's otherwise, always recording MPPI's action as the label (MPPI keeps planning in the
  background). Episodes: A* waypoint following between random free cells of the large maze
  (cell centres, switch within 0.45 m, random start offset and heading) and, for a quarter of
  them, hops of 1.5-4 m on an open floor. An episode ends at ``--episode-steps`` or when the ant
  flips. After each round the policy is refitted (warm start) on all the data and its 7
  symmetric copies (MSE on actions, Adam; the ant is symmetric under 8 mirror/quarter-turn leg
  relabellings, see ``augment``; ``--no-augment`` skips them), scored on 20 fixed 512-step maze
  tasks, and written to ``--out`` if it is the best so far; the labels go to
  ``--work``/``--dataset-name`` (default runs/ant_policy/dataset.npz). When collection ends, a
  policy is fitted from scratch on all the data for ``--final-grad-steps`` and kept if it
  scores at least as well as the best round (long fits matter: 4k / 10k / 30k / 60k Adam steps
  gave 0.05 / 0.30 / 0.50 / 0.55 eval success on the same 42.5k labels). ``--resume DATASET
  --start-round R`` continues from saved labels as if their R rounds were done.
  ``--lookahead 2 --rollout-gain 1.2 --min-cells 4 --max-cells 8`` collect the data the way the
  policy is deployed: lifted intermediate waypoints (for MPPI's labels too), gained rollouts,
  long paths.
- ``refit`` (:func:`refit`): only that final fit, on saved labels.
- ``retune`` (:func:`retune`): only score given weights over ``--gains`` and write them with
  the best gain (and a waypoint lookahead and an MPPI guard threshold, when given).

Output gain (``--gains``, ``policy.MLPPolicy``): MSE regression onto noisy MPPI labels averages
them into a weak gait (0.4-0.9 m/s on open floor against MPPI's 3 m/s), too slow for 6-8-cell
paths in 512 steps; multiplying the last layer's pre-tanh output by ~1.2 restores the speed
(more flips above ~1.3). Every score picks the best gain of ``--gains`` and stores it.

Recipe of the shipped ``policy.npz``: 59,003 MPPI labels in all, about 1.5 h of one core. It
grew while it ran, so it is a chain of runs, each starting from the files of the one before
(the datasets stay in runs/ant_policy, not shipped); the first two runs used earlier versions
of this script, the first without augmentation and with 128 hidden units:

1. DAgger rounds 0-1 (stopped after round 1; labels: ``dataset_r0r1.npz``)::

       collect --minutes 60 --no-augment --hidden 128

2. Rounds 2-5 on top of them, 38 minutes (labels: ``dataset_r5.npz``)::

       collect --minutes 38 --resume runs/ant_policy/dataset_r0r1.npz --start-round 2

3. A fresh 60k-step fit on those labels (the "refit policy")::

       refit runs/ant_policy/dataset_r5.npz

4. Round 6, 13 minutes, collected the way the policy is deployed, rolling out the refit policy::

       collect --resume runs/ant_policy/dataset_r5.npz --start-round 6 --init-policy REFIT.npz \\
           --rollout-gain 1.2 --lookahead 2.0 --min-cells 4 --max-cells 8 --episode-steps 400 \\
           --round-steps 100000 --minutes 13 --gains 1.0 1.1 1.2 1.3 \\
           --out runs/ant_policy/policy_r6.npz --dataset-name dataset_r6.npz

5. Gain 1.2 and a 2.5 m lookahead::

       retune runs/ant_policy/policy_r6.npz --gains 1.2 --policy-lookahead 2.5 --out envs/ant_control/policy.npz

6. Gain 1.4 with the MPPI guard at up z 0.9::

       retune envs/ant_control/policy.npz --gains 1.4 --policy-lookahead 2.5 --guard-up 0.9 \\
           --out envs/ant_control/policy.npz

The gains, the lookahead and the guard of steps 5-6 were chosen on ``bench/bench_ant.py --seed 7
--policy-tasks 100`` tuning tasks.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack, closing
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ablate.data.shards import temp_beside
from envs.ant_control import AntSim, _target, follow_waypoints, make_ant_sim
from envs.ant_control.mppi import MPPIController
from envs.ant_control.policy import LAYERS, WEIGHTS, MLPPolicy, features
from envs.maze import MazeGrid

OPEN_MAP = [[1] * 12] + [[1] + [0] * 10 + [1] for _ in range(7)] + [[1] * 12]
PARAMS = ("mean", "std", *LAYERS)  # the network's arrays in a weights file
Task = tuple[np.ndarray, np.ndarray]  # start xy (2,), waypoints (K, 2)


@dataclass(frozen=True)
class Fitting:
    """How a policy is fitted and scored (every mode but ``retune``)."""

    seed: int = 0
    hidden: int = 256
    augment: bool = True  # fit on the data and its 7 symmetric copies
    grad_steps: int = 4000  # per DAgger round (warm start)
    final_grad_steps: int = 60000  # the fit from scratch on all data at the end (and refit)
    gains: tuple[float, ...] = (1.0,)  # output gains tried when scoring; the best is stored
    eval_tasks: int = 20


@dataclass(frozen=True)
class Dagger:
    """How DAgger collects labels (``collect``)."""

    minutes: float = 60.0  # wall-clock budget for collection
    rounds: int | None = None  # at most this many rounds (None: until the budget is spent)
    round0_steps: int = 12000
    round_steps: int = 6000
    episode_steps: int = 300
    min_cells: int = 2  # shortest A* path of a maze episode
    max_cells: int = 6  # longest
    lookahead: float = 0.0  # lift intermediate waypoints nearer than this (m; 0: off)
    rollout_gain: float = 1.0  # output gain of the policy when DAgger executes it


class Score(NamedTuple):
    """A policy's eval success and flip fractions, with the goal lift and output gain tried
    that gave them."""

    success: float
    flips: float
    lift: float
    gain: float


# ---------------------------------------------------------------------------------------------
# Files: plain arrays, written atomically, read without pickles.


def save_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> Path:
    """Write ``arrays`` to ``path`` as a plain ``.npz``, atomically (``temp_beside`` the file,
    then ``os.replace``); object arrays, which would need pickles, are refused."""
    path = Path(path)
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    pickled = [k for k, v in arrays.items() if v.dtype.hasobject]
    if pickled:
        raise TypeError(f"{path}: object arrays {pickled} would be pickled")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_beside(path)
    try:
        with open(tmp, "wb") as f:  # a file object: np.savez would add ".npz" to a name
            np.savez(f, **arrays)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz``, read with ``allow_pickle=False``."""
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def load_params(path: Path) -> tuple[dict[str, np.ndarray], float]:
    """The network's arrays (float64) of a weights file and its goal lift (0 if it has none)."""
    arrays = load_npz(path)
    return {k: arrays[k].astype(np.float64) for k in PARAMS}, float(arrays.get("lift", 0.0))


@dataclass
class Labels:
    """The aggregated DAgger data: features (N, 30) and MPPI's actions (N, 8), episode by
    episode; saved as ``x`` and ``y`` of a dataset ``.npz``."""

    x: list[np.ndarray] = field(default_factory=list)
    y: list[np.ndarray] = field(default_factory=list)

    def add(self, x: np.ndarray, y: np.ndarray) -> None:
        self.x.append(x)
        self.y.append(y)

    def __len__(self) -> int:
        return sum(map(len, self.x))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """All of it: x (N, 30), y (N, 8)."""
        return np.concatenate(self.x), np.concatenate(self.y)

    def save(self, path: Path) -> Path:
        x, y = self.arrays()
        return save_npz(path, {"x": x, "y": y})

    @classmethod
    def load(cls, path: Path) -> Labels:
        arrays = load_npz(path)
        return cls([arrays["x"]], [arrays["y"]])


# ---------------------------------------------------------------------------------------------
# Episodes.


def maze_task(sim: AntSim, rng: np.random.Generator, min_cells: int = 1, max_cells: int = 8) -> Task:
    """Random start xy (2,) and A* waypoints (K, 2) between free cells ``min..max_cells`` apart."""
    grid = MazeGrid(layout=tuple(map(tuple, sim.maze.maze_map)))
    cells = grid.free_cells
    while True:
        a, b = (cells[i] for i in rng.choice(len(cells), 2, replace=False))
        path = grid.astar(a, b)
        if min_cells <= len(path) - 1 <= max_cells:
            centres = np.array([sim.maze.cell_rowcol_to_xy(np.array(c)) for c in path])
            return centres[0], centres[1:]


def open_task(sim: AntSim, rng: np.random.Generator, hops: int = 6) -> Task:
    """Random start (2,) and ``hops`` goals 1.5-4 m apart inside the open floor's walls."""
    lo, hi = np.array([-18.0, -10.0]), np.array([18.0, 10.0])
    pts = [rng.uniform(lo, hi)]
    while len(pts) <= hops:
        ang, r = rng.uniform(-np.pi, np.pi), rng.uniform(1.5, 4.0)
        nxt = pts[-1] + r * np.array([np.cos(ang), np.sin(ang)])
        if np.all(nxt > lo) and np.all(nxt < hi):
            pts.append(nxt)
    return pts[0], np.array(pts[1:])


def evaluation_tasks(sim: AntSim, n: int, seed: int) -> list[Task]:
    """The ``n`` fixed maze tasks (1-8 cells) every policy of a run is scored on."""
    rng = np.random.default_rng(10_000 + seed)
    return [maze_task(sim, rng) for _ in range(n)]


def run_episode(sim: AntSim, expert: MPPIController, policy: MLPPolicy | None, start: np.ndarray,
                waypoints: np.ndarray, yaw: float, beta: float, steps: int, rng: np.random.Generator,
                switch: float = 0.45, lookahead: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """DAgger episode; returns features (T, 30) and expert labels (T, 8).

    ``lookahead`` > 0 shows both MPPI and the policy an intermediate waypoint nearer than that
    at that distance (``follow_waypoints``' rule), so the labels teach walking through waypoints
    in the states the deployed policy (which gets the same lifted targets) visits.
    """
    sim.reset_to(start + rng.uniform(-0.5, 0.5, 2), yaw=yaw)
    expert.reset()
    feats, labels, k = [], [], 0
    for _ in range(steps):
        xy = sim.xy()
        while k < len(waypoints) - 1 and np.linalg.norm(xy - waypoints[k]) < switch:
            k += 1
        goal = _target(xy, waypoints[k], k < len(waypoints) - 1, lookahead)
        label = expert.act(sim, goal)
        f = features(sim.obs(), xy, goal)
        feats.append(f)
        labels.append(label)
        use_expert = policy is None or rng.random() < beta
        sim.step(label if use_expert else policy.forward(f))
        if sim.flipped():
            break
    return np.array(feats), np.array(labels)


def collect_round(labels: Labels, maze: AntSim, floor: AntSim, expert: MPPIController,
                  policy: MLPPolicy | None, r: int, rng: np.random.Generator, deadline: float,
                  dagger: Dagger, tick: Callable[[], None] = lambda: None) -> int:
    """Run the episodes of DAgger round ``r`` (beta 0.5^r, 1 in round 0) into ``labels`` until
    the round's label count or the ``deadline`` (a ``time.time()``) is reached; returns the
    number of labels added. ``tick`` is called after each episode (progress)."""
    beta = 1.0 if r == 0 else 0.5**r
    target = dagger.round0_steps if r == 0 else dagger.round_steps
    n = 0
    while n < target and time.time() < deadline:
        on_floor = rng.random() < 0.25
        sim = floor if on_floor else maze
        start, wps = open_task(sim, rng) if on_floor else maze_task(sim, rng, dagger.min_cells, dagger.max_cells)
        x, y = run_episode(sim, expert, policy, start, wps, rng.uniform(-np.pi, np.pi), beta,
                           dagger.episode_steps, rng, lookahead=dagger.lookahead)
        labels.add(x, y)
        n += len(x)
        tick()
    return n


# ---------------------------------------------------------------------------------------------
# Symmetries and fitting.

# The ant's symmetries (checked by simulation in tests/test_ant_control.py). qpos joints are
# ordered h1 a1 h2 a2 h3 a3 h4 a4, actuators h4 a4 h1 a1 h2 a2 h3 a3 (legs 1-4 at body
# (+,+), (-,+), (-,-), (+,-)). MIRROR: world y -> -y (leg 1 <-> 4, 2 <-> 3, hips change sign).
# TURN: relabel leg k as leg k+1 and turn the torso by -90 degrees about its z axis (the same
# physical ant); some ankles change sign.
MIRROR = {"joints": (np.array([6, 7, 4, 5, 2, 3, 0, 1]), np.array([-1, 1, -1, 1, -1, 1, -1, 1.0])),
          "actions": (np.array([2, 3, 0, 1, 6, 7, 4, 5]), np.array([-1, 1, -1, 1, -1, 1, -1, 1.0]))}
TURN = {"joints": (np.array([6, 7, 0, 1, 2, 3, 4, 5]), np.array([1, 1, 1, -1, 1, 1, 1, -1.0])),
        "actions": (np.array([6, 7, 0, 1, 2, 3, 4, 5]), np.array([1, -1, 1, 1, 1, -1, 1, 1.0]))}


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion products (..., 4) of (w, x, y, z) arrays."""
    w1, x1, y1, z1 = (a[..., i] for i in range(4))
    w2, x2, y2, z2 = (b[..., i] for i in range(4))
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], -1)


def transform(obs: np.ndarray, goal: np.ndarray, action: np.ndarray,
              kind: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Apply MIRROR or TURN to obs (..., 27), goal vector (..., 2) from the torso, action (..., 8)."""
    (jp, js), (ap, as_) = kind["joints"], kind["actions"]
    o, g = obs.copy(), goal.copy()
    o[..., 5:13] = js * obs[..., 5:13][..., jp]
    o[..., 19:27] = js * obs[..., 19:27][..., jp]
    if kind is MIRROR:
        o[..., 1:5] = obs[..., 1:5] * [1, -1, 1, -1]
        o[..., 14] = -obs[..., 14]
        o[..., 16:19] = obs[..., 16:19] * [-1, 1, -1]
        g[..., 1] = -goal[..., 1]
    else:
        o[..., 1:5] = _qmul(obs[..., 1:5], np.array([np.cos(np.pi / 4), 0, 0, -np.sin(np.pi / 4)]))
        o[..., 16] = -obs[..., 17]
        o[..., 17] = obs[..., 16]
    return o, g, as_ * action[..., ap]


def augment(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 8 symmetric copies (D4) of features x (N, 30) and labels y (N, 8): (8N, 30), (8N, 8).

    A feature row is the observation of an ant at the origin with zero heading (its first 27
    entries) plus the goal vector, so each copy is transformed there and re-featurised.
    """
    xs, ys = [], []
    obs, goal, act = x[:, :27], x[:, 27:29], y
    for _ in range(4):
        for o, g, a in ((obs, goal, act), transform(obs, goal, act, MIRROR)):
            xs.append(features(o, np.zeros_like(g), g))
            ys.append(a)
        obs, goal, act = transform(obs, goal, act, TURN)
    return np.concatenate(xs), np.concatenate(ys)


def training_set(x: np.ndarray, y: np.ndarray, augmented: bool) -> tuple[np.ndarray, np.ndarray]:
    """What the policy is fitted on: the data and its symmetric copies, or the data alone."""
    return augment(x, y) if augmented else (x, y)


def normalisation(x: np.ndarray) -> dict[str, np.ndarray]:
    """Input normalisation of a fresh policy: the training set's mean and std (+ 1e-3)."""
    return {"mean": x.mean(0), "std": x.std(0) + 1e-3}


def fit(x: np.ndarray, y: np.ndarray, params: dict[str, np.ndarray], seed: int, grad_steps: int,
        hidden: int, lr: float = 1e-3) -> tuple[dict[str, np.ndarray], float]:
    """Train the MLP (MSE) on x (N, 30), y (N, 8); returns the numpy parameter dict and the last
    batch's loss. ``params`` gives the normalisation (mean, std) and, if it has them, the
    weights to start from. About 27 ms an Adam step (batch 512, 256 wide) on one core."""
    import torch

    torch.manual_seed(seed)
    net = torch.nn.Sequential(
        torch.nn.Linear(x.shape[1], hidden), torch.nn.ReLU(),
        torch.nn.Linear(hidden, hidden), torch.nn.ReLU(),
        torch.nn.Linear(hidden, 8), torch.nn.Tanh(),
    )
    linears = [net[0], net[2], net[4]]
    if params is not None and "w0" in params:  # warm start
        with torch.no_grad():
            for i, lin in enumerate(linears):
                lin.weight.copy_(torch.from_numpy(params[f"w{i}"].T.copy()))
                lin.bias.copy_(torch.from_numpy(params[f"b{i}"].copy()))
    mean, std = params["mean"], params["std"]
    xt = torch.from_numpy(((x - mean) / std).astype(np.float32))
    yt = torch.from_numpy(y.astype(np.float32))
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=1e-5)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, grad_steps)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(grad_steps):
        idx = torch.randint(0, len(xt), (512,), generator=gen)
        loss = torch.nn.functional.mse_loss(net(xt[idx]), yt[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    out = {"mean": mean, "std": std}
    for i, lin in enumerate(linears):
        out[f"w{i}"] = lin.weight.detach().numpy().T.astype(np.float64)
        out[f"b{i}"] = lin.bias.detach().numpy().astype(np.float64)
    return out, float(loss.detach())


# ---------------------------------------------------------------------------------------------
# Scoring and the weights file.


def evaluate(sim: AntSim, policy: MLPPolicy, tasks: Sequence[Task], steps: int = 512) -> tuple[float, float]:
    """Fractions of (start, waypoints) tasks succeeded (reached without ever flipping, as
    bench/bench_ant.py counts) and of flips, with ``policy``."""
    success = flipped = 0
    for start, wps in tasks:
        sim.reset_to(start)
        out = follow_waypoints(sim, policy, wps, steps)
        success += out["success"]
        flipped += out["flipped"]
    return success / len(tasks), flipped / len(tasks)


# Goal lifts tried when scoring (see policy.MLPPolicy). A 2-3 m lift rescued weakly trained
# policies (5% -> 35% eval success after 4k Adam steps) but spoils holding the final goal
# (the ant circles it); the 60k-step policy scores 0.50 without a lift and 0.55 with 2 m, so
# none is used by default.
LIFTS = (0.0,)


def score(sim: AntSim, params: dict[str, np.ndarray], tasks: Sequence[Task], lifts: Sequence[float] = LIFTS,
          gains: Sequence[float] = (1.0,)) -> Score:
    """Best (success, flips, lift, gain) of the policy ``params`` over the goal ``lifts`` and
    output ``gains`` (see ``policy.MLPPolicy``) tried; ties go to fewer flips, then the first."""
    best = None
    for lift in lifts:
        for gain in gains:
            success, flips = evaluate(sim, MLPPolicy(params, lift=lift, gain=gain), tasks)
            if best is None or (success, -flips) > (best[0], -best[1]):
                best = Score(success, flips, lift, gain)
    return best


def weights(params: dict[str, np.ndarray], lift: float, gain: float = 1.0, lookahead: float | None = None,
            guard_up: float | None = None) -> dict[str, np.ndarray]:
    """The arrays written to the weights file (``lookahead`` and ``guard_up`` only when given)."""
    out = {**{k: params[k].astype(np.float32) for k in PARAMS}, "lift": np.array(lift),
           "gain": np.array(gain)}
    if lookahead is not None:
        out["lookahead"] = np.array(lookahead)
    if guard_up is not None:
        out["guard_up"] = np.array(guard_up)
    return out


# ---------------------------------------------------------------------------------------------
# The modes.


def final_fit(labels: Labels, sim: AntSim, eval_tasks: Sequence[Task], fitting: Fitting, out: Path,
              best: float = -1.0) -> float:
    """Fit a fresh policy on all of ``labels`` for ``final_grad_steps``, score it, and write it
    to ``out`` if it scores at least ``best``; returns its eval success."""
    x, y = labels.arrays()
    xa, ya = training_set(x, y, fitting.augment)
    t0 = time.time()
    params, loss = fit(xa, ya, normalisation(xa), fitting.seed, fitting.final_grad_steps, fitting.hidden)
    s = score(sim, params, eval_tasks, gains=fitting.gains)
    print(f"final fit on {len(x)} labels ({len(xa)} with copies): loss {loss:.4f}, "
          f"eval success {s.success:.2f}, flips {s.flips:.2f} (lift {s.lift}, gain {s.gain}), "
          f"{time.time() - t0:.0f} s")
    if s.success >= best:
        save_npz(out, weights(params, s.lift, s.gain))
        print(f"wrote {out}")
    return s.success


def resume_policy(labels: Labels, init_policy: Path | None, sim: AntSim, eval_tasks: Sequence[Task],
                  fitting: Fitting, out: Path) -> tuple[dict[str, np.ndarray], float]:
    """The policy DAgger resumes with: ``init_policy``'s weights, or a ``grad_steps`` fit on the
    resumed ``labels``; scored and written to ``out``. Returns its parameters and eval success."""
    if init_policy is not None:
        params, _ = load_params(init_policy)
    else:
        xa, ya = training_set(*labels.arrays(), fitting.augment)
        params, _ = fit(xa, ya, normalisation(xa), fitting.seed, fitting.grad_steps, fitting.hidden)
    s = score(sim, params, eval_tasks, gains=fitting.gains)
    save_npz(out, weights(params, s.lift, s.gain))
    print(f"resumed from {len(labels)} labels: eval success {s.success:.2f} (gain {s.gain})")
    return params, s.success


def train_round(labels: Labels, params: dict[str, np.ndarray] | None, r: int, sim: AntSim,
                eval_tasks: Sequence[Task], fitting: Fitting) -> tuple[dict[str, np.ndarray], Score, float]:
    """Refit after DAgger round ``r``: ``grad_steps`` on all labels, warm-started from ``params``
    (whose normalisation is kept; a fresh one in the first round), then scored. Returns the
    parameters, their score and the fit's last loss."""
    xa, ya = training_set(*labels.arrays(), fitting.augment)
    params, loss = fit(xa, ya, normalisation(xa) if params is None else params, fitting.seed + r,
                       fitting.grad_steps, fitting.hidden)
    return params, score(sim, params, eval_tasks, gains=fitting.gains), loss


def collect(out: Path = WEIGHTS, work: Path = Path("runs/ant_policy"), fitting: Fitting = Fitting(),
            dagger: Dagger = Dagger(), dataset_name: str = "dataset.npz", resume: Path | None = None,
            start_round: int = 1, init_policy: Path | None = None) -> float:
    """DAgger from MPPI, then the final fit (see the module docstring); returns the eval success
    of the policy ``out`` holds.

    Makes ``out`` (the best policy so far, after each round and the final fit) and
    ``work/dataset_name`` (all labels, after each round). Takes ``dagger.minutes`` of collection
    (MPPI: about 23 s per 512 labels on one core; the shipped policy's runs collected for 38 and
    13 minutes after a first one stopped after round 1), plus per round a ``grad_steps`` fit
    (4k steps: about 2 min) and scoring (20 tasks: seconds a gain), plus the final fit
    (60k steps: about half an hour). ``resume`` continues from saved labels as round
    ``start_round``, rolling out ``init_policy`` or a quick fit on them."""
    from tqdm import tqdm

    rng = np.random.default_rng(fitting.seed)
    with ExitStack() as stack:
        maze = stack.enter_context(closing(make_ant_sim(seed=fitting.seed)))
        eval_tasks = evaluation_tasks(maze, fitting.eval_tasks, fitting.seed)
        floor = stack.enter_context(closing(make_ant_sim(OPEN_MAP, seed=fitting.seed)))
        expert = MPPIController(seed=fitting.seed)
        labels, params, best, r = Labels(), None, -1.0, 0
        t0 = time.time()
        deadline = t0 + 60 * dagger.minutes
        if resume is not None:
            labels, r = Labels.load(resume), start_round
            params, best = resume_policy(labels, init_policy, maze, eval_tasks, fitting, out)
        bar = stack.enter_context(tqdm(total=int(dagger.minutes * 60), unit="s", desc="collect"))

        def tick() -> None:
            bar.n = min(int(time.time() - t0), bar.total)
            bar.set_postfix(round=r, beta=f"{1.0 if r == 0 else 0.5**r:.2f}", labels=len(labels), best=best)

        done = 0
        while time.time() < deadline and (dagger.rounds is None or done < dagger.rounds):
            policy = None if params is None else MLPPolicy(params, gain=dagger.rollout_gain)  # no lift
            collect_round(labels, maze, floor, expert, policy, r, rng, deadline, dagger, tick)
            params, s, loss = train_round(labels, params, r, maze, eval_tasks, fitting)
            tqdm.write(f"round {r}: {len(labels)} labels, loss {loss:.4f}, eval success {s.success:.2f}, "
                       f"flips {s.flips:.2f} (lift {s.lift}, gain {s.gain}), {time.time() - t0:.0f} s")
            labels.save(work / dataset_name)
            if s.success >= best:
                best = s.success
                save_npz(out, weights(params, s.lift, s.gain))
                tqdm.write(f"  wrote {out}")
            r, done = r + 1, done + 1
        bar.close()
        return max(best, final_fit(labels, maze, eval_tasks, fitting, out, best))


def refit(dataset: Path, out: Path = WEIGHTS, fitting: Fitting = Fitting()) -> float:
    """Fit a fresh policy on saved labels (a ``collect`` dataset) for ``final_grad_steps``, score
    it on the eval tasks and write it to ``out``; returns its eval success. Makes ``out``; takes
    the fit (60k Adam steps: about half an hour of one core) and seconds of scoring."""
    labels = Labels.load(dataset)
    with closing(make_ant_sim(seed=fitting.seed)) as maze:
        return final_fit(labels, maze, evaluation_tasks(maze, fitting.eval_tasks, fitting.seed), fitting, out)


def retune(policy: Path, out: Path = WEIGHTS, gains: Sequence[float] = (1.0,), lookahead: float | None = None,
           guard_up: float | None = None, seed: int = 0, eval_tasks: int = 20) -> Score:
    """Score the weights file ``policy`` with each output gain of ``gains`` (and the waypoint
    ``lookahead`` and MPPI guard ``guard_up``, when given) and write its network, lift and the
    best gain to ``out``, with ``lookahead`` and ``guard_up`` if given (entries of those names
    in ``policy`` are not carried over); returns the best score. Makes ``out``; takes
    ``eval_tasks`` 512-step tasks a gain: about 1 s each with the guard, 0.2 s without."""
    params, lift = load_params(policy)
    best = None
    with closing(make_ant_sim(seed=seed)) as maze:
        tasks = evaluation_tasks(maze, eval_tasks, seed)
        for gain in gains:
            success, flips = evaluate(maze, MLPPolicy(params, lift=lift, gain=gain, lookahead=lookahead,
                                                      guard_up=guard_up), tasks)
            print(f"gain {gain}: eval success {success:.2f}, flips {flips:.2f}", flush=True)
            if best is None or (success, -flips) > (best.success, -best.flips):
                best = Score(success, flips, lift, gain)
    save_npz(out, weights(params, lift, best.gain, lookahead, guard_up))
    print(f"wrote {out} with gain {best.gain}, lookahead {lookahead}, guard_up {guard_up} "
          f"(eval success {best.success:.2f}, flips {best.flips:.2f})")
    return best


# ---------------------------------------------------------------------------------------------
# Command line.


def parser() -> argparse.ArgumentParser:
    """The command line: one subcommand a mode, with its options."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--seed", type=int, default=0)
    common.add_argument("--out", type=Path, default=WEIGHTS, help="the weights file written")
    common.add_argument("--eval-tasks", type=int, default=20, help="maze tasks a policy is scored on")
    common.add_argument("--gains", type=float, nargs="+", default=[1.0],
                        help="output gains tried when scoring a policy; the best is stored with it")
    fitting = argparse.ArgumentParser(add_help=False)
    fitting.add_argument("--hidden", type=int, default=256)
    fitting.add_argument("--grad-steps", type=int, default=4000, help="per DAgger round (warm start)")
    fitting.add_argument("--final-grad-steps", type=int, default=60000,
                         help="the fit from scratch on all data at the end (and refit)")
    fitting.add_argument("--no-augment", dest="augment", action="store_false",
                         help="train on the collected data only, not its 8 symmetric copies")

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    modes = ap.add_subparsers(dest="mode", required=True)
    c = modes.add_parser("collect", parents=[common, fitting], help="DAgger from MPPI, then the final fit")
    c.add_argument("--minutes", type=float, default=60.0, help="wall-clock budget for collection")
    c.add_argument("--rounds", type=int, default=None, help="stop after this many rounds (default: --minutes)")
    c.add_argument("--work", type=Path, default=Path("runs/ant_policy"), help="where the dataset goes")
    c.add_argument("--dataset-name", default="dataset.npz",
                   help="file name of the aggregated dataset written to --work after each round")
    c.add_argument("--round0-steps", type=int, default=12000)
    c.add_argument("--round-steps", type=int, default=6000)
    c.add_argument("--episode-steps", type=int, default=300)
    c.add_argument("--min-cells", type=int, default=2, help="shortest A* path of a maze episode")
    c.add_argument("--max-cells", type=int, default=6, help="longest A* path of a maze episode")
    c.add_argument("--lookahead", type=float, default=0.0,
                   help="in episodes, lift intermediate waypoints nearer than this many metres "
                        "to this distance for MPPI and the policy alike (0: off)")
    c.add_argument("--rollout-gain", type=float, default=1.0,
                   help="output gain of the policy when DAgger executes it")
    c.add_argument("--resume", type=Path, default=None,
                   help="start from this dataset.npz (x, y) as if its rounds were done; "
                        "--start-round says how many")
    c.add_argument("--start-round", type=int, default=1)
    c.add_argument("--init-policy", type=Path, default=None,
                   help="with --resume: roll out (and warm-start from) these weights instead of "
                        "a quick fit on the resumed data")
    f = modes.add_parser("refit", parents=[common, fitting], help="only the final fit, on saved labels")
    f.add_argument("dataset", type=Path, help="a dataset.npz (x, y) written by collect")
    t = modes.add_parser("retune", parents=[common], help="only pick the output gain of weights")
    t.add_argument("policy", type=Path, help="the weights file to score")
    t.add_argument("--policy-lookahead", type=float, default=None,
                   help="the waypoint lookahead (m) to score with and store in the weights "
                        "(default: none stored, MLPPolicy's 2 m)")
    t.add_argument("--guard-up", type=float, default=None,
                   help="the MPPI guard threshold (up-axis z, see policy.MLPPolicy) to score with "
                        "and store in the weights")
    return ap


def settings(cls: type[Fitting] | type[Dagger], args: argparse.Namespace) -> Fitting | Dagger:
    """A ``Fitting`` or ``Dagger`` from the parsed options of the same names."""
    return cls(**{f.name: tuple(v) if isinstance(v := getattr(args, f.name), list) else v
                  for f in fields(cls)})


def main(argv: list[str] | None = None) -> None:
    """Run the mode ``argv`` names, on one CPU thread."""
    args = parser().parse_args(argv)
    import torch  # after parsing: -h stays quick

    torch.set_num_threads(1)
    if args.mode == "collect":
        collect(args.out, args.work, settings(Fitting, args), settings(Dagger, args), args.dataset_name,
                args.resume, args.start_round, args.init_policy)
    elif args.mode == "refit":
        refit(args.dataset, args.out, settings(Fitting, args))
    else:
        retune(args.policy, args.out, args.gains, args.policy_lookahead, args.guard_up, args.seed,
               args.eval_tasks)


if __name__ == "__main__":
    main()
