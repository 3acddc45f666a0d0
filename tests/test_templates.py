"""Templates: each kind has its shape, objects are placed as configured, seeds reproduce."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ablate.stl import Always, And, Atom, Eventually, Formula, Not, Or, Until, parse
from ablate.stl.templates import TEMPLATES, SceneConfig, sample_template

SCENE = SceneConfig()


def draw(template: str, n: int, seed: int = 0, scene: SceneConfig = SCENE):
    rng = np.random.default_rng(seed)
    return [sample_template(template, scene, rng) for _ in range(n)]


def top_clauses(f: Formula) -> tuple[Formula, ...]:
    return f.args if isinstance(f, And) else (f,)


def is_avoid(c: Formula) -> bool:
    return isinstance(c, Always) and isinstance(c.child, Not) and isinstance(c.child.child, Atom)


def is_reach(c: Formula) -> bool:
    inner = c.child if isinstance(c, Eventually) else None
    if isinstance(inner, Always):  # a stay: F[ta,tb] G[0,td] O
        inner = inner.child if inner.a == 0 and 3 <= inner.b <= 9 else None
    return isinstance(inner, Atom)


@pytest.mark.parametrize("template", TEMPLATES)
def test_same_seed_same_samples(template: str) -> None:
    a, b = draw(template, 20, seed=3), draw(template, 20, seed=3)
    assert [s.formula for s in a] == [s.formula for s in b]
    assert all(np.array_equal(x.start, y.start) for x, y in zip(a, b))
    assert [s.formula for s in a] != [s.formula for s in draw(template, 20, seed=4)]


@pytest.mark.parametrize("template", TEMPLATES)
def test_objects_are_placed_as_configured(template: str) -> None:
    for s in draw(template, 100):
        objects = list(s.goals + s.obstacles)
        assert 1 <= len(s.goals) <= 4 and len(s.obstacles) <= 6
        for o in s.goals:
            assert SCENE.goal_size[0] <= o.r <= SCENE.goal_size[1]
        for o in s.obstacles:
            assert SCENE.obstacle_size[0] <= o.r <= SCENE.obstacle_size[1]
        for o in objects:
            c = np.array(o.center)
            assert np.all(c >= np.array(SCENE.lower) + 1.05 * o.r - 1e-9)
            assert np.all(c <= np.array(SCENE.upper) - 1.05 * o.r + 1e-9)
        for p, q in itertools.combinations(objects, 2):
            gap = np.linalg.norm(np.subtract(p.center, q.center)) - p.r - q.r
            assert gap >= 1.05 - 1e-9
        assert np.all(np.abs(s.start) <= 4.5)
        for o in objects:
            assert np.linalg.norm(s.start - np.array(o.center)) - o.r >= 1.05 - 1e-9
        # every atom in the formula is one of the placed objects, and every object is used
        atoms = {n for n in s.formula.walk() if isinstance(n, Atom)}
        assert atoms == set(objects)
        assert parse(str(s.formula)) == s.formula


def test_single_is_one_reach_and_avoids() -> None:
    for s in draw("single", 100):
        clauses = top_clauses(s.formula)
        reaches = [c for c in clauses if is_reach(c)]
        assert len(reaches) == 1 and reaches[0].a < reaches[0].b <= SCENE.last
        assert sum(is_avoid(c) for c in clauses) == len(s.obstacles) == len(clauses) - 1
        assert all(c.b == SCENE.last for c in clauses if is_avoid(c))


@pytest.mark.heavy(10)
def test_multi_is_and_or_tree_of_reaches() -> None:
    roots = set()
    for s in draw("multi", 200):
        clauses = [c for c in top_clauses(s.formula) if not is_avoid(c)]
        root = clauses[0] if len(clauses) == 1 else And(tuple(clauses))
        roots.add(type(root))
        assert isinstance(root, (And, Or))
        for operand in root.args:
            if is_reach(operand):
                continue
            assert isinstance(operand, (And, Or)) and type(operand) is not type(root)
            assert all(is_reach(r) for r in operand.args)  # depth <= 2
        assert 2 <= len(s.goals) <= 4
    assert roots == {And, Or}


def test_sequential_nests_goals_in_order_within_the_horizon() -> None:
    for s in draw("sequential", 100):
        node = next(c for c in top_clauses(s.formula) if not is_avoid(c))
        order = []
        while isinstance(node, Eventually) and isinstance(node.child, And):
            goal, node = node.child.args
            order.append(goal)
        assert is_reach(node)
        order.append(node.child if isinstance(node.child, Atom) else node.child.child)
        assert tuple(order) == s.goals
        bs = [n.b for n in s.formula.walk() if isinstance(n, Eventually)]
        assert sum(bs) <= SCENE.last


def test_partial_orders_goals_with_until() -> None:
    for s in draw("partial", 100):
        clauses = top_clauses(s.formula)
        untils = [c for c in clauses if isinstance(c, Until)]
        assert untils, "at least one ordering"
        order_graph = {}
        for u in untils:
            assert isinstance(u.left, Not) and (u.a, u.b) == (0, SCENE.last)
            p, q = u.left.child, u.right
            assert p in s.goals and q in s.goals and p != q
            order_graph.setdefault(q, set()).add(p)
            assert Eventually(0, SCENE.last, p) in clauses  # the later goal is reached too
        # the orderings come from one total order: no cycles
        for q, ps in order_graph.items():
            for p in ps:
                assert q not in order_graph.get(p, set())


def test_three_d_scene_uses_spheres_and_cubes() -> None:
    scene = SceneConfig(
        lower=(0.0, -0.75, 0.62), upper=(0.9, 0.75, 1.1), start_lower=(0.1, -0.6, 0.7),
        start_upper=(0.8, 0.6, 1.0), goal_shape="cube", goal_size=(0.06, 0.1),
        obstacle_shape="sphere", obstacle_size=(0.05, 0.1), edge_gap=0.02, start_gap=0.02,
    )
    for template in TEMPLATES:
        for s in draw(template, 10, scene=scene):
            kinds = {n.kind for n in s.formula.walk() if isinstance(n, Atom)}
            assert kinds <= {"cube", "sphere"} and "cube" in kinds
            assert s.start.shape == (3,)


def test_bad_config_and_template_name_are_clear_errors() -> None:
    with pytest.raises(ValueError, match="unknown template 'loop'.*single"):
        sample_template("loop", SCENE, np.random.default_rng(0))
    with pytest.raises(ValueError, match="goal_shape='sphere'"):
        SceneConfig(goal_shape="sphere")
    with pytest.raises(ValueError, match="sum to 1"):
        SceneConfig(obstacle_probs=(0.5,) * 7)
