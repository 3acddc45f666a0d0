"""The paper's four specification templates (eq. 5) with object placement from a scene config.

``single``: one reach and the avoids. ``multi``: an and/or tree (depth <= 2) of reaches and the
avoids. ``sequential``: ``F(O_1 & F(O_2 & ...))`` with nested windows that fit the horizon
(``sequential_windows="budgeted"``) or drawn as the reference code draws them (``"reference"``).
``partial``: orderings ``!O_p U[0,T] O_q`` ("q before p") joined with reaches, and the avoids.

A reach is ``F[ta,tb] O`` or, with probability ``stay_prob``, ``F[ta,tb] G[0,td] O``; an avoid
is ``G[0,T] !O`` with T the last step. Everything is drawn from a ``numpy.random.Generator``,
so a seed fixes the specification, its objects and the start position.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ablate.stl.formula import (
    ATOMS,
    Always,
    And,
    Atom,
    Eventually,
    Formula,
    Not,
    Or,
    Until,
)

TEMPLATES: tuple[str, ...] = ("single", "multi", "sequential", "partial")
SEQUENTIAL_WINDOWS: tuple[str, ...] = ("budgeted", "reference")


@dataclass(frozen=True)
class SceneConfig:
    """Where objects go and how specifications are timed. Defaults: Linear/Dubins.

    Sizes are radii for circle/sphere and side lengths for box/cube."""

    lower: tuple[float, ...] = (-5.0, -5.0)
    upper: tuple[float, ...] = (5.0, 5.0)
    horizon: int = 64
    goal_shape: str = "circle"
    goal_size: tuple[float, float] = (0.5, 0.75)
    obstacle_shape: str = "circle"
    obstacle_size: tuple[float, float] = (0.75, 1.5)
    obstacle_counts: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6)
    obstacle_probs: tuple[float, ...] = (0.2, 0.15, 0.15, 0.15, 0.15, 0.1, 0.1)
    goal_counts: tuple[int, ...] = (2, 3, 4)  # multi, sequential and partial
    inside_factor: float = 1.05  # centers at least this x bounding radius inside the bounds
    edge_gap: float = 1.05  # free space between any two objects
    start_lower: tuple[float, ...] = (-4.5, -4.5)
    start_upper: tuple[float, ...] = (4.5, 4.5)
    start_gap: float = 1.05  # free space between the start and any object
    stay_prob: float = 0.5
    stay_steps: tuple[int, int] = (3, 9)
    max_tries: int = 1000
    sequential_windows: str = "budgeted"  # budgeted | reference (see _sequential)

    def __post_init__(self) -> None:
        if self.sequential_windows not in SEQUENTIAL_WINDOWS:
            raise ValueError(f"SceneConfig: sequential_windows={self.sequential_windows!r}; choose one of "
                             f"{', '.join(SEQUENTIAL_WINDOWS)}")
        dim = len(self.lower)
        if len(self.upper) != dim or len(self.start_lower) != dim or len(self.start_upper) != dim:
            raise ValueError("SceneConfig: lower, upper, start_lower, start_upper differ in length")
        for role in ("goal", "obstacle"):
            shape = getattr(self, f"{role}_shape")
            if shape not in ATOMS or ATOMS[shape].dim != dim:
                fits = sorted(k for k, v in ATOMS.items() if v.dim == dim)
                raise ValueError(f"SceneConfig: {role}_shape={shape!r}; for {dim}-D use one of {fits}")
            lo, hi = getattr(self, f"{role}_size")
            if not 0 < lo <= hi:
                raise ValueError(f"SceneConfig: {role}_size must satisfy 0 < low <= high")
        if len(self.obstacle_counts) != len(self.obstacle_probs):
            raise ValueError("SceneConfig: obstacle_counts and obstacle_probs differ in length")
        if not np.isclose(sum(self.obstacle_probs), 1.0):
            raise ValueError("SceneConfig: obstacle_probs must sum to 1")
        if min(self.goal_counts) < 2:
            raise ValueError("SceneConfig: goal_counts must be >= 2")
        if self.horizon < 2 * max(self.goal_counts):
            raise ValueError("SceneConfig: horizon too short for the largest goal count")

    @property
    def dim(self) -> int:
        return len(self.lower)

    @property
    def last(self) -> int:
        """Last time step, T = horizon - 1."""
        return self.horizon - 1


@dataclass(frozen=True)
class TemplateSample:
    """One drawn specification: its formula, template name, objects and start position."""

    formula: Formula
    template: str
    goals: tuple[Atom, ...]
    obstacles: tuple[Atom, ...]
    start: np.ndarray = field(compare=False)  # (dim,)


# ----------------------------------------------------------------------------- placement


def _edge_gap(center: np.ndarray, radius: float, placed: list[tuple[np.ndarray, float]]) -> float:
    """Smallest free distance from a ball (center, radius) to the placed ones (+inf if none)."""
    if not placed:
        return np.inf
    return min(float(np.linalg.norm(center - c)) - radius - r for c, r in placed)


def _place(role: str, placed: list, scene: SceneConfig, rng: np.random.Generator) -> Atom | None:
    """Draw one object clear of ``placed`` by rejection; None after ``max_tries``."""
    cls = ATOMS[getattr(scene, f"{role}_shape")]
    lower, upper = np.asarray(scene.lower), np.asarray(scene.upper)
    for _ in range(scene.max_tries):
        # Rounded to 4 decimals so formula text stays short; checks use the rounded values.
        size = round(float(rng.uniform(*getattr(scene, f"{role}_size"))), 4)
        radius = cls(*np.zeros(scene.dim), size).bounding_radius
        margin = scene.inside_factor * radius
        if np.any(upper - lower <= 2 * margin):
            continue
        center = rng.uniform(lower + margin, upper - margin).round(4)
        center = np.clip(center, lower + margin, upper - margin)
        if _edge_gap(center, radius, placed) >= scene.edge_gap:
            placed.append((center, radius))
            return cls(*(float(c) for c in center), size)
    return None


def place_objects(
    n_goals: int, n_obstacles: int, scene: SceneConfig, rng: np.random.Generator
) -> tuple[list[Atom], list[Atom]]:
    """Goals first (all required), then as many obstacles as fit."""
    placed: list[tuple[np.ndarray, float]] = []
    goals = [_place("goal", placed, scene, rng) for _ in range(n_goals)]
    if any(g is None for g in goals):
        raise RuntimeError(f"could not place {n_goals} goals in {scene.max_tries} tries each")
    obstacles = [_place("obstacle", placed, scene, rng) for _ in range(n_obstacles)]
    return goals, [o for o in obstacles if o is not None]


def sample_start(objects: list[Atom], scene: SceneConfig, rng: np.random.Generator) -> np.ndarray:
    """A start position (dim,) in the start box, ``start_gap`` clear of every object."""
    placed = [(np.asarray(o.center), o.bounding_radius) for o in objects]
    for _ in range(scene.max_tries):
        start = rng.uniform(scene.start_lower, scene.start_upper)
        if _edge_gap(start, 0.0, placed) >= scene.start_gap:
            return start
    raise RuntimeError(f"no start position clear of the objects in {scene.max_tries} tries")


# ----------------------------------------------------------------------------- clauses


def reach(obj: Atom, first: int, last: int, scene: SceneConfig, rng: np.random.Generator) -> Formula:
    """``F[ta,tb] O`` with first <= ta < tb <= last, or with a stay ``F[ta,tb] G[0,td] O``."""
    ta = int(rng.integers(first, last))
    tb = int(rng.integers(ta + 1, last + 1))
    return reach_window(obj, ta, tb, scene, rng)


def reach_window(obj: Atom, ta: int, tb: int, scene: SceneConfig, rng: np.random.Generator) -> Formula:
    """``F[ta,tb] O`` or, with probability ``stay_prob``, ``F[ta,tb] G[0,td] O``."""
    if rng.random() < scene.stay_prob:
        td = int(rng.integers(scene.stay_steps[0], scene.stay_steps[1] + 1))
        return Eventually(ta, tb, Always(0, td, obj))
    return Eventually(ta, tb, obj)


def _avoid(obstacles: list[Atom], scene: SceneConfig) -> list[Formula]:
    return [Always(0, scene.last, Not(o)) for o in obstacles]


def _conj(clauses: list[Formula]) -> Formula:
    """n-ary And, flattening top-level Ands so ``phi_and & phi_avoid`` stays one node."""
    flat: list[Formula] = []
    for c in clauses:
        flat.extend(c.args if isinstance(c, And) else (c,))
    return flat[0] if len(flat) == 1 else And(tuple(flat))


def _single(goals, obstacles, scene, rng) -> Formula:
    return _conj([reach(goals[0], 0, scene.last, scene, rng), *_avoid(obstacles, scene)])


def _multi(goals, obstacles, scene, rng) -> Formula:
    """Root And/Or over groups of goals; a group of >= 2 becomes the opposite operator."""
    root, inner = (And, Or) if rng.random() < 0.5 else (Or, And)
    n = len(goals)
    n_groups = int(rng.integers(2, n + 1))
    cuts = np.sort(rng.choice(np.arange(1, n), size=n_groups - 1, replace=False))
    order = rng.permutation(n)
    operands: list[Formula] = []
    for group in np.split(order, cuts):
        reaches = [reach(goals[i], 0, scene.last, scene, rng) for i in group]
        operands.append(reaches[0] if len(reaches) == 1 else inner(tuple(reaches)))
    return _conj([root(tuple(operands)), *_avoid(obstacles, scene)])


def reference_window(horizon: int, rng: np.random.Generator) -> tuple[int, int]:
    """A nested sequential window as the reference draws it (``generate_scene_v1.py``,
    ``_random_f_interval(small_a=True)``, with ``nt`` = the horizon H): ``ta ~ U{0..m-1}``,
    ``tb ~ U{H-m..H-1}``, m = 16 for H > 64, 8 for 32 < H <= 64, else 4. Loose: together the
    nested windows need not fit the horizon, so the order matters more than the timing."""
    m = 16 if horizon > 64 else 8 if horizon > 32 else 4
    return int(rng.integers(0, m)), int(rng.integers(horizon - m, horizon))


def _sequential(goals, obstacles, scene, rng) -> Formula:
    """``F[a1,b1](O_1 & F[a2,b2](O_2 & ... F[an,bn] O_n))``. Budgeted: each window within
    ``horizon // n`` steps, so the sum of the b's is <= T; only the innermost goal may get a
    stay. Reference: every window from :func:`reference_window`, and every goal a stay with
    probability ``stay_prob`` (``F[a,b](G[0,td] O_1 & F[..](...))``), as the reference has."""
    if scene.sequential_windows == "reference":
        ta, tb = reference_window(scene.horizon, rng)
        node = reach_window(goals[-1], ta, tb, scene, rng)
        for goal in reversed(goals[:-1]):
            ta, tb = reference_window(scene.horizon, rng)
            visit = reach_window(goal, ta, tb, scene, rng)  # F[ta,tb] O or F[ta,tb] G[0,td] O
            node = Eventually(ta, tb, And((visit.child, node)))
        return _conj([node, *_avoid(obstacles, scene)])
    budget = scene.horizon // len(goals)
    node = reach(goals[-1], 0, budget - 1, scene, rng)
    for goal in reversed(goals[:-1]):
        ta = int(rng.integers(0, budget - 1))
        tb = int(rng.integers(ta + 1, budget))
        node = Eventually(ta, tb, And((goal, node)))
    return _conj([node, *_avoid(obstacles, scene)])


def _partial(goals, obstacles, scene, rng) -> Formula:
    """Orderings "q before p" as ``!O_p U[0,T] O_q`` over a random total order, each later
    goal p also reached (``F[0,T] O_p``); goals outside every ordering get timed reaches."""
    n = len(goals)
    order = rng.permutation(n)
    pairs = [(int(order[j]), int(order[i])) for i in range(n) for j in range(i + 1, n)]
    n_pairs = int(rng.integers(1, n))
    chosen = [pairs[k] for k in sorted(rng.choice(len(pairs), size=n_pairs, replace=False))]
    clauses: list[Formula] = [Until(0, scene.last, Not(goals[p]), goals[q]) for p, q in chosen]
    later = sorted({p for p, _ in chosen})
    clauses += [Eventually(0, scene.last, goals[p]) for p in later]
    in_pair = {i for pair in chosen for i in pair}
    clauses += [reach(goals[i], 0, scene.last, scene, rng) for i in range(n) if i not in in_pair]
    return _conj([*clauses, *_avoid(obstacles, scene)])


_BUILDERS = {"single": _single, "multi": _multi, "sequential": _sequential, "partial": _partial}


def check_template(template: str) -> None:
    if template not in _BUILDERS:
        raise ValueError(f"unknown template {template!r}; choose one of {list(TEMPLATES)}")


def build_formula(template: str, goals: list[Atom], obstacles: list[Atom], scene: SceneConfig,
                  rng: np.random.Generator) -> Formula:
    """The specification of ``template`` over objects placed by the caller (envs with their
    own placement, e.g. Panda's table); timing and structure are drawn from ``rng``."""
    check_template(template)
    return _BUILDERS[template](goals, obstacles, scene, rng)


def sample_template(
    template: str, scene: SceneConfig, rng: np.random.Generator
) -> TemplateSample:
    """Draw one specification of ``template`` with its objects and a clear start position."""
    check_template(template)
    n_goals = 1 if template == "single" else int(rng.choice(scene.goal_counts))
    n_obstacles = int(rng.choice(scene.obstacle_counts, p=scene.obstacle_probs))
    goals, obstacles = place_objects(n_goals, n_obstacles, scene, rng)
    formula = build_formula(template, goals, obstacles, scene, rng)
    start = sample_start(goals + obstacles, scene, rng)
    return TemplateSample(formula, template, tuple(goals), tuple(obstacles), start)
