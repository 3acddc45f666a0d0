"""Distil the MPPI controller into the small MLP policy with DAgger; writes ``policy.npz``.

    python -m envs.ant_control.train_policy [--minutes 60] [--seed 0] [--out envs/ant_control/policy.npz]

Round 0 runs MPPI alone (beta = 1); round r >= 1 executes, at each step, MPPI's action with
probability beta_r = 0.5^r and the current policy's otherwise, always recording MPPI's action as
the label (MPPI keeps planning in the background). Episodes: A* waypoint following between
random free cells of the large maze (cell centres, switch within 0.45 m, random start offset and
heading) and, for a quarter of them, hops of 1.5-4 m on an open floor. An episode ends at
``--episode-steps`` or when the ant flips. After each round the policy is retrained on all the
data and its 7 symmetric copies (MSE on actions, Adam; the ant is symmetric under 8
mirror/quarter-turn leg relabellings, see ``augment``; ``--no-augment`` skips them), scored on
20 fixed 512-step maze tasks (for each goal ``lift`` in ``LIFTS``, see ``policy.MLPPolicy``),
and the best policy so far is written atomically (temp file + rename).
The dataset is kept in ``--work`` (default runs/ant_policy). Uses one CPU thread.

    --resume runs/ant_policy/dataset.npz --start-round 2   continue DAgger from saved data
    --refit runs/ant_policy/dataset.npz                    only refit on saved data
    --retune envs/ant_control/policy.npz --gains 1 1.2     only pick the output gain of weights
             [--policy-lookahead 2.5] [--guard-up 0.9]     (and store a lookahead, an MPPI guard)

Output gain (``--gains``, ``policy.MLPPolicy``): MSE regression onto noisy MPPI labels averages
them into a weak gait (0.4-0.9 m/s on open floor against MPPI's 3 m/s), too slow for 6-8-cell
paths in 512 steps; multiplying the last layer's pre-tanh output by ~1.2 restores the speed
(more flips above ~1.3). Every score picks the best gain of ``--gains`` and stores it.
``--lookahead 2 --rollout-gain 1.2 --min-cells 4 --max-cells 8`` collect DAgger data the way the
policy is deployed: lifted intermediate waypoints (for MPPI's labels too), gained rollouts, long
paths.

When collection ends, a policy is fitted from scratch on all the data for
``--final-grad-steps`` and kept if it scores at least as well as the best round (long fits
matter: 4k / 10k / 30k / 60k Adam steps gave 0.05 / 0.30 / 0.50 / 0.55 eval success on the
same 42.5k labels).

How the shipped ``policy.npz`` was made (one thread each, ``OMP_NUM_THREADS=1``; the recipe
grew while it ran, so it is a chain, and the first two runs used earlier versions of this
script: no augmentation and 128 hidden units in the first; the datasets stay in
runs/ant_policy, not shipped):

    python -m envs.ant_control.train_policy --minutes 60 --no-augment --hidden 128   # stopped after round 1
    python -m envs.ant_control.train_policy --minutes 38 --resume runs/ant_policy/dataset_r0r1.npz --start-round 2
    python -m envs.ant_control.train_policy --refit runs/ant_policy/dataset_r5.npz         # 60k steps
    python -m envs.ant_control.train_policy --resume runs/ant_policy/dataset_r5.npz --start-round 6 \
        --init-policy <the refit policy> --rollout-gain 1.2 --lookahead 2.0 --min-cells 4 --max-cells 8 \
        --episode-steps 400 --round-steps 100000 --minutes 13 --gains 1.0 1.1 1.2 1.3 \
        --out runs/ant_policy/policy_r6.npz --dataset-name dataset_r6.npz
    python -m envs.ant_control.train_policy --retune runs/ant_policy/policy_r6.npz --gains 1.2 \
        --policy-lookahead 2.5 --out envs/ant_control/policy.npz
    python -m envs.ant_control.train_policy --retune envs/ant_control/policy.npz --gains 1.4 \
        --policy-lookahead 2.5 --guard-up 0.9 --out envs/ant_control/policy.npz   # the MPPI guard

59,003 MPPI labels in all, about 1.5 h of one core. Gain 1.2 and lookahead 2.5 m, then gain
1.4 with the MPPI guard at up z 0.9, were chosen on ``bench/bench_ant.py --seed 7
--policy-tasks 100`` tuning tasks.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from envs.ant_control import _target, follow_waypoints, make_ant_sim
from envs.ant_control.mppi import MPPIController
from envs.ant_control.policy import LAYERS, WEIGHTS, MLPPolicy, features
from envs.maze import MazeGrid

OPEN_MAP = [[1] * 12] + [[1] + [0] * 10 + [1] for _ in range(7)] + [[1] * 12]


def maze_task(sim, rng, min_cells=1, max_cells=8):
    """Random start xy (2,) and A* waypoints (K, 2) between free cells ``min..max_cells`` apart."""
    grid = MazeGrid(layout=tuple(map(tuple, sim.maze.maze_map)))
    cells = grid.free_cells
    while True:
        a, b = (cells[i] for i in rng.choice(len(cells), 2, replace=False))
        path = grid.astar(a, b)
        if min_cells <= len(path) - 1 <= max_cells:
            centres = np.array([sim.maze.cell_rowcol_to_xy(np.array(c)) for c in path])
            return centres[0], centres[1:]


def open_task(sim, rng, hops=6):
    """Random start (2,) and ``hops`` goals 1.5-4 m apart inside the open floor's walls."""
    lo, hi = np.array([-18.0, -10.0]), np.array([18.0, 10.0])
    pts = [rng.uniform(lo, hi)]
    while len(pts) <= hops:
        ang, r = rng.uniform(-np.pi, np.pi), rng.uniform(1.5, 4.0)
        nxt = pts[-1] + r * np.array([np.cos(ang), np.sin(ang)])
        if np.all(nxt > lo) and np.all(nxt < hi):
            pts.append(nxt)
    return pts[0], np.array(pts[1:])


def run_episode(sim, expert, policy, start, waypoints, yaw, beta, steps, rng, switch=0.45,
                lookahead=0.0):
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


# The ant's symmetries (checked by simulation in tests/test_ant_control.py). qpos joints are
# ordered h1 a1 h2 a2 h3 a3 h4 a4, actuators h4 a4 h1 a1 h2 a2 h3 a3 (legs 1-4 at body
# (+,+), (-,+), (-,-), (+,-)). MIRROR: world y -> -y (leg 1 <-> 4, 2 <-> 3, hips change sign).
# TURN: relabel leg k as leg k+1 and turn the torso by -90 degrees about its z axis (the same
# physical ant); some ankles change sign.
MIRROR = {"joints": (np.array([6, 7, 4, 5, 2, 3, 0, 1]), np.array([-1, 1, -1, 1, -1, 1, -1, 1.0])),
          "actions": (np.array([2, 3, 0, 1, 6, 7, 4, 5]), np.array([-1, 1, -1, 1, -1, 1, -1, 1.0]))}
TURN = {"joints": (np.array([6, 7, 0, 1, 2, 3, 4, 5]), np.array([1, 1, 1, -1, 1, 1, 1, -1.0])),
        "actions": (np.array([6, 7, 0, 1, 2, 3, 4, 5]), np.array([1, -1, 1, 1, 1, -1, 1, 1.0]))}


def _qmul(a, b):
    """Quaternion products (..., 4) of (w, x, y, z) arrays."""
    w1, x1, y1, z1 = (a[..., i] for i in range(4))
    w2, x2, y2, z2 = (b[..., i] for i in range(4))
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], -1)


def transform(obs, goal, action, kind):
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


def augment(x, y):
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


def fit(x, y, params, seed, grad_steps, hidden, lr=1e-3):
    """Train the MLP (MSE) on x (N, 30), y (N, 8); returns the numpy parameter dict."""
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


def evaluate(sim, policy, tasks, steps=512):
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


def score(sim, params, tasks, lifts=LIFTS, gains=(1.0,)):
    """Best (success, flips, lift, gain) of the policy ``params`` over the goal ``lifts`` and
    output ``gains`` (see ``policy.MLPPolicy``) tried; ties go to fewer flips, then the first."""
    best = None
    for lift in lifts:
        for gain in gains:
            success, flips = evaluate(sim, MLPPolicy(params, lift=lift, gain=gain), tasks)
            if best is None or (success, -flips) > (best[0], -best[1]):
                best = (success, flips, lift, gain)
    return best


def weights(params, lift, gain=1.0, lookahead=None, guard_up=None):
    """The arrays written to the weights file (``lookahead`` and ``guard_up`` only when given)."""
    out = {**{k: params[k].astype(np.float32) for k in ("mean", "std", *LAYERS)}, "lift": np.array(lift),
           "gain": np.array(gain)}
    if lookahead is not None:
        out["lookahead"] = np.array(lookahead)
    if guard_up is not None:
        out["guard_up"] = np.array(guard_up)
    return out


def save_atomic(path: Path, arrays: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def final_fit(args, maze, eval_tasks, x, y, best=-1.0) -> float:
    """Fit a fresh policy on x (N, 30), y (N, 8) for ``--final-grad-steps``, score it, and write
    it to ``args.out`` if it scores at least ``best``; returns its eval success."""
    xa, ya = augment(x, y) if args.augment else (x, y)
    params = {"mean": xa.mean(0), "std": xa.std(0) + 1e-3}
    t0 = time.time()
    params, loss = fit(xa, ya, params, args.seed, args.final_grad_steps, args.hidden)
    success, flips, lift, gain = score(maze, params, eval_tasks, gains=args.gains)
    print(f"final fit on {len(x)} labels ({len(xa)} with copies): loss {loss:.4f}, "
          f"eval success {success:.2f}, flips {flips:.2f} (lift {lift}, gain {gain}), "
          f"{time.time() - t0:.0f} s")
    if success >= best:
        save_atomic(args.out, weights(params, lift, gain))
        print(f"wrote {args.out}")
    return success


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="wall-clock budget for collection")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=WEIGHTS)
    ap.add_argument("--work", type=Path, default=Path("runs/ant_policy"))
    ap.add_argument("--round0-steps", type=int, default=12000)
    ap.add_argument("--round-steps", type=int, default=6000)
    ap.add_argument("--episode-steps", type=int, default=300)
    ap.add_argument("--hidden", type=int, default=256)
    ap.add_argument("--grad-steps", type=int, default=4000, help="per DAgger round (warm start)")
    ap.add_argument("--final-grad-steps", type=int, default=60000,
                    help="the fit from scratch on all data at the end (and for --refit)")
    ap.add_argument("--eval-tasks", type=int, default=20)
    ap.add_argument("--no-augment", dest="augment", action="store_false",
                    help="train on the collected data only, not its 8 symmetric copies")
    ap.add_argument("--resume", type=Path, default=None,
                    help="start from this dataset.npz (x, y) as if its rounds were done; "
                         "--start-round says how many")
    ap.add_argument("--start-round", type=int, default=1)
    ap.add_argument("--refit", type=Path, default=None,
                    help="skip collection: fit on this dataset.npz (x, y), evaluate, write --out")
    ap.add_argument("--dataset-name", default="dataset.npz",
                    help="file name of the aggregated dataset written to --work after each round")
    ap.add_argument("--min-cells", type=int, default=2, help="shortest A* path of a maze episode")
    ap.add_argument("--max-cells", type=int, default=6, help="longest A* path of a maze episode")
    ap.add_argument("--lookahead", type=float, default=0.0,
                    help="in episodes, lift intermediate waypoints nearer than this many metres "
                         "to this distance for MPPI and the policy alike (0: off)")
    ap.add_argument("--gains", type=float, nargs="+", default=[1.0],
                    help="output gains tried when scoring a policy; the best is stored with it")
    ap.add_argument("--rollout-gain", type=float, default=1.0,
                    help="output gain of the policy when DAgger executes it")
    ap.add_argument("--init-policy", type=Path, default=None,
                    help="with --resume: roll out (and warm-start from) these weights instead of "
                         "a quick fit on the resumed data")
    ap.add_argument("--policy-lookahead", type=float, default=None,
                    help="with --retune: the waypoint lookahead (m) to score with and store in "
                         "the weights (default: none stored, MLPPolicy's 2 m)")
    ap.add_argument("--guard-up", type=float, default=None,
                    help="with --retune: the MPPI guard threshold (up-axis z, see policy.MLPPolicy) "
                         "to score with and store in the weights")
    ap.add_argument("--retune", type=Path, default=None,
                    help="skip collection and fitting: score these weights over --gains on the "
                         "eval tasks and write them with the best gain to --out")
    args = ap.parse_args(argv)

    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)
    rng = np.random.default_rng(args.seed)
    maze = make_ant_sim(seed=args.seed)
    eval_rng = np.random.default_rng(10_000 + args.seed)
    eval_tasks = [maze_task(maze, eval_rng) for _ in range(args.eval_tasks)]
    if args.retune is not None:
        try:
            with np.load(args.retune, allow_pickle=False) as f:
                params = {k: f[k].astype(np.float64) for k in ("mean", "std", *LAYERS)}
                lift = float(f["lift"]) if "lift" in f.files else 0.0
            best = None
            for gain in args.gains:
                policy = MLPPolicy(params, lift=lift, gain=gain, lookahead=args.policy_lookahead,
                                   guard_up=args.guard_up)
                success, flips = evaluate(maze, policy, eval_tasks)
                print(f"gain {gain}: eval success {success:.2f}, flips {flips:.2f}", flush=True)
                if best is None or (success, -flips) > (best[0], -best[1]):
                    best = (success, flips, gain)
            success, flips, gain = best
            save_atomic(args.out, weights(params, lift, gain, args.policy_lookahead, args.guard_up))
            print(f"wrote {args.out} with gain {gain}, lookahead {args.policy_lookahead}, "
                  f"guard_up {args.guard_up} "
                  f"(eval success {success:.2f}, flips {flips:.2f})")
        finally:
            maze.close()
        return
    if args.refit is not None:
        try:
            with np.load(args.refit, allow_pickle=False) as f:
                final_fit(args, maze, eval_tasks, f["x"], f["y"])
        finally:
            maze.close()
        return
    floor = make_ant_sim(OPEN_MAP, seed=args.seed)
    expert = MPPIController(seed=args.seed)
    data_x, data_y, params, policy = [], [], None, None
    best, deadline, r = -1.0, time.time() + 60 * args.minutes, 0
    if args.resume is not None:
        with np.load(args.resume, allow_pickle=False) as f:
            data_x, data_y = [f["x"]], [f["y"]]
        if args.init_policy is not None:
            with np.load(args.init_policy, allow_pickle=False) as f:
                params = {k: f[k].astype(np.float64) for k in ("mean", "std", *LAYERS)}
        else:
            xa, ya = augment(data_x[0], data_y[0]) if args.augment else (data_x[0], data_y[0])
            params = {"mean": xa.mean(0), "std": xa.std(0) + 1e-3}
            params, _ = fit(xa, ya, params, args.seed, args.grad_steps, args.hidden)
        policy, r = MLPPolicy(params, gain=args.rollout_gain), args.start_round
        best, _, lift, gain = score(maze, params, eval_tasks, gains=args.gains)
        save_atomic(args.out, weights(params, lift, gain))
        print(f"resumed from {len(data_x[0])} labels: eval success {best:.2f} (gain {gain})")
    bar = tqdm(total=int(args.minutes * 60), unit="s", desc="collect")
    t0 = time.time()
    try:
        while time.time() < deadline:
            beta = 1.0 if r == 0 else 0.5**r
            target = args.round0_steps if r == 0 else args.round_steps
            n = 0
            while n < target and time.time() < deadline:
                on_floor = rng.random() < 0.25
                sim = floor if on_floor else maze
                start, wps = open_task(sim, rng) if on_floor else maze_task(sim, rng, args.min_cells, args.max_cells)
                x, y = run_episode(sim, expert, policy, start, wps, rng.uniform(-np.pi, np.pi),
                                   beta, args.episode_steps, rng, lookahead=args.lookahead)
                data_x.append(x)
                data_y.append(y)
                n += len(x)
                bar.n = min(int(time.time() - t0), bar.total)
                bar.set_postfix(round=r, beta=f"{beta:.2f}", labels=sum(map(len, data_x)), best=best)
            x, y = np.concatenate(data_x), np.concatenate(data_y)
            xa, ya = augment(x, y) if args.augment else (x, y)
            if params is None:
                params = {"mean": xa.mean(0), "std": xa.std(0) + 1e-3}
            params, loss = fit(xa, ya, params, args.seed + r, args.grad_steps, args.hidden)
            policy = MLPPolicy(params, gain=args.rollout_gain)  # DAgger rolls out without lift
            success, flips, lift, gain = score(maze, params, eval_tasks, gains=args.gains)
            tqdm.write(f"round {r}: {len(x)} labels, loss {loss:.4f}, eval success {success:.2f}, "
                       f"flips {flips:.2f} (lift {lift}, gain {gain}), {time.time() - t0:.0f} s")
            save_atomic(args.work / args.dataset_name, {"x": x, "y": y})
            if success >= best:
                best = success
                save_atomic(args.out, weights(params, lift, gain))
                tqdm.write(f"  wrote {args.out}")
            r += 1
        bar.close()
        final_fit(args, maze, eval_tasks, np.concatenate(data_x), np.concatenate(data_y), best)
    finally:
        bar.close()
        maze.close()
        floor.close()


if __name__ == "__main__":
    main()
