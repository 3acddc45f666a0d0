"""Exact robustness checked against rtamt's discrete-time offline monitor.

Random formulas over circle/box atoms are evaluated two ways:

* ``ablate.stl.signal`` on the positions, at every time step;
* rtamt on the atoms' margin signals, computed here independently in numpy, one input
  variable ``p_i`` per distinct atom, each leaf written as ``(p_i >= 0)``.

rtamt's ``until`` leaves t' out of the left side, so the paper's ``A U[a,b] B`` is written as
``(A) until[a:b] ((A) and (B))``. rtamt clips windows at the trace end and gives -inf / +inf
for windows that lie entirely past it, the same as ablate.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import torch

rtamt = pytest.importorskip("rtamt")

from ablate.stl import (  # noqa: E402
    Always,
    And,
    Box,
    Circle,
    Eventually,
    Not,
    Or,
    Until,
    batch_robustness,
    robustness,
    signal,
)

N_FORMULAS = 240
TRAJ_PER_FORMULA = 3


# ----------------------------------------------------------------------------- generator


class _Gen:
    """Random formulas of bounded depth; leaves are drawn from a small per-formula atom pool
    so that atoms repeat (and share one rtamt variable)."""

    def __init__(self, rng: np.random.Generator, length: int) -> None:
        self.rng = rng
        self.length = length
        self.pool = [self.atom() for _ in range(int(rng.integers(2, 5)))]

    def atom(self):
        r = self.rng
        x, y = (float(v) for v in np.round(r.uniform(-1.5, 1.5, 2), 3))
        if r.random() < 0.5:
            return Circle(x, y, float(np.round(r.uniform(0.3, 1.5), 3)))
        return Box(x, y, float(np.round(r.uniform(0.5, 2.5), 3)))

    def interval(self) -> tuple[int, int]:
        r, L = self.rng, self.length
        u = r.random()
        if u < 0.1:  # entirely past the trace end
            a = int(r.integers(L, L + 4))
        elif u < 0.3:  # starts near the end: clipped for most t
            a = int(r.integers(max(0, L - 4), L))
        else:
            a = int(r.integers(0, 4))
        b = a + int(r.integers(0, 7))
        return a, b

    def formula(self, depth: int):
        r = self.rng
        if depth == 0 or r.random() < 0.15:
            return self.pool[int(r.integers(len(self.pool)))]
        op = r.choice(["not", "and", "or", "F", "G", "U"], p=[0.1, 0.15, 0.15, 0.2, 0.2, 0.2])
        if op == "not":
            return Not(self.formula(depth - 1))
        if op in ("and", "or"):
            args = tuple(self.formula(depth - 1) for _ in range(int(r.integers(2, 5))))
            return And(args) if op == "and" else Or(args)
        a, b = self.interval()
        if op == "F":
            return Eventually(a, b, self.formula(depth - 1))
        if op == "G":
            return Always(a, b, self.formula(depth - 1))
        return Until(a, b, self.formula(depth - 1), self.formula(depth - 1))


def _trajectories(rng: np.random.Generator, n: int, length: int) -> np.ndarray:
    """Small random walks around the origin: (n, L, 2) float64."""
    start = rng.uniform(-1.5, 1.5, (n, 1, 2))
    steps = rng.normal(0.0, 0.35, (n, length - 1, 2))
    return np.concatenate([start, start + np.cumsum(steps, axis=1)], axis=1)


# ----------------------------------------------------------------------------- reference


def _margin(atom, traj: np.ndarray) -> np.ndarray:
    """Independent numpy margin of an atom along one trajectory (L, 2) -> (L,)."""
    dx = traj[:, 0] - atom.x
    dy = traj[:, 1] - atom.y
    if isinstance(atom, Circle):
        return atom.r - np.sqrt(dx * dx + dy * dy)
    if isinstance(atom, Box):
        return atom.side / 2.0 - np.maximum(np.abs(dx), np.abs(dy))
    raise AssertionError(f"unexpected atom {atom!r}")


def _to_rtamt(f, names: dict) -> str:
    if isinstance(f, (Circle, Box)):
        if f not in names:
            names[f] = f"p{len(names)}"
        return f"({names[f]} >= 0)"
    if isinstance(f, Not):
        return f"not({_to_rtamt(f.child, names)})"
    if isinstance(f, (And, Or)):
        word = " and " if isinstance(f, And) else " or "
        return "(" + word.join(_to_rtamt(c, names) for c in f.args) + ")"
    if isinstance(f, Eventually):
        return f"eventually[{f.a}:{f.b}]({_to_rtamt(f.child, names)})"
    if isinstance(f, Always):
        return f"always[{f.a}:{f.b}]({_to_rtamt(f.child, names)})"
    if isinstance(f, Until):
        left = _to_rtamt(f.left, names)
        right = _to_rtamt(f.right, names)
        return f"(({left}) until[{f.a}:{f.b}] (({left}) and ({right})))"
    raise AssertionError(f"unexpected node {f!r}")


def _rtamt_signal(f, traj: np.ndarray) -> np.ndarray:
    names: dict = {}
    spec_text = _to_rtamt(f, names)
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in names.values():
        spec.declare_var(name, "float")
    spec.spec = spec_text
    spec.parse()
    length = traj.shape[0]
    data = {"time": list(range(length))}
    for atom, name in names.items():
        data[name] = [float(v) for v in _margin(atom, traj)]
    out = spec.evaluate(data)
    assert [t for t, _ in out] == list(range(length))
    return np.array([v for _, v in out], dtype=np.float64)


# ----------------------------------------------------------------------------- cases


def _op_tags(f, length: int) -> set[str]:
    """Which features a formula exercises (used to check the random set covers them all)."""
    tags = set()
    for node in f.walk():
        name = type(node).__name__
        tags.add(name)
        if isinstance(node, (And, Or)) and len(node.args) > 2:
            tags.add(name + "3+")
        if isinstance(node, (Eventually, Always, Until)):
            if node.a > length - 1:
                tags.add("window-past-end")
            elif node.b > 0:
                tags.add("window-clipped")  # clipped for t > L-1-b at least
            if any(isinstance(c, (Eventually, Always, Until)) for n in node.children for c in n.walk()):
                tags.add("nested-temporal")
    return tags


def _cases():
    rng = np.random.default_rng(20240611)
    cases = []
    for _ in range(N_FORMULAS):
        length = int(rng.integers(8, 21))
        gen = _Gen(rng, length)
        depth = int(rng.integers(1, 5))
        f = gen.formula(depth)
        trajs = _trajectories(rng, TRAJ_PER_FORMULA, length)
        cases.append((f, trajs))
    return cases


CASES = _cases()


def test_random_formulas_cover_every_operator():
    tags = Counter()
    for f, trajs in CASES:
        tags.update(_op_tags(f, trajs.shape[1]))
    needed = {
        "Circle", "Box", "Not", "And", "Or", "And3+", "Or3+", "Eventually", "Always",
        "Until", "nested-temporal", "window-clipped", "window-past-end",
    }
    missing = needed - set(tags)
    assert not missing, f"random formulas never use {missing}"
    assert all(tags[t] >= 10 for t in needed), tags


@pytest.mark.parametrize("idx", range(N_FORMULAS))
def test_signal_matches_rtamt(idx):
    f, trajs = CASES[idx]
    pos = torch.from_numpy(trajs)
    got = signal(f, pos).numpy()
    assert got.shape == trajs.shape[:2]
    expected = np.stack([_rtamt_signal(f, traj) for traj in trajs])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12, err_msg=str(f))


def test_signal_values_are_not_trivial():
    """Guard against a vacuous comparison: a good share of the compared values are finite
    and of both signs, and infinities of both signs appear too."""
    vals = np.concatenate([signal(f, torch.from_numpy(t)).numpy().ravel() for f, t in CASES])
    finite = vals[np.isfinite(vals)]
    assert finite.size > 0.5 * vals.size
    assert (finite > 0).mean() > 0.1 and (finite < 0).mean() > 0.1
    assert np.isposinf(vals).any() and np.isneginf(vals).any()


def test_robustness_is_signal_at_t0():
    for f, trajs in CASES:
        pos = torch.from_numpy(trajs)
        np.testing.assert_allclose(
            robustness(f, pos).numpy(), signal(f, pos).numpy()[:, 0], rtol=1e-12, atol=0,
            err_msg=str(f),
        )
        # the method on the node agrees with the function
        np.testing.assert_array_equal(f.robustness(pos).numpy(), robustness(f, pos).numpy())


def test_batch_robustness_matches_per_formula():
    rng = np.random.default_rng(7)
    length = 12
    formulas, trajs = [], []
    for _ in range(16):
        gen = _Gen(rng, length)
        formulas.append(gen.formula(3))
        trajs.append(_trajectories(rng, 5, length))
    pos = torch.from_numpy(np.stack(trajs))  # (F, S, L, 2)
    got = batch_robustness(formulas, pos)
    assert got.shape == (16, 5)
    expected = torch.stack([robustness(f, p) for f, p in zip(formulas, pos)])
    np.testing.assert_array_equal(got.numpy(), expected.numpy())
    # a single (S, L, d) batch is shared by every formula
    shared = pos[3]
    got_shared = batch_robustness(formulas, shared)
    expected_shared = torch.stack([robustness(f, shared) for f in formulas])
    np.testing.assert_array_equal(got_shared.numpy(), expected_shared.numpy())


def test_batch_robustness_rejects_wrong_formula_count():
    f = Eventually(0, 2, Circle(0, 0, 1))
    with pytest.raises(ValueError, match="F = 2"):
        batch_robustness([f, f], torch.zeros(3, 4, 5, 2, dtype=torch.float64))


def test_float32_agrees_with_float64():
    for f, trajs in CASES[:80]:
        p64 = torch.from_numpy(trajs)
        s64 = signal(f, p64).numpy()
        s32 = signal(f, p64.float())
        assert s32.dtype == torch.float32
        np.testing.assert_allclose(s32.double().numpy(), s64, rtol=1e-5, atol=1e-5, err_msg=str(f))


def test_exact_robustness_is_differentiable():
    a, b, c = Circle(0.5, 0.0, 1.0), Box(-0.5, 0.5, 1.5), Circle(1.0, 1.0, 0.8)
    f = And(
        (
            Eventually(1, 4, a),
            Always(0, 3, Or((b, Not(c)))),
            Until(0, 5, Not(c), Eventually(0, 2, b)),
        )
    )
    length = f.horizon + 2  # no window of f is clipped at t = 0
    rng = np.random.default_rng(3)
    pos = torch.from_numpy(_trajectories(rng, 6, length)).requires_grad_(True)
    rho = robustness(f, pos)
    assert torch.isfinite(rho).all()
    rho.sum().backward()
    assert pos.grad is not None and pos.grad.shape == pos.shape
    assert torch.isfinite(pos.grad).all()
    assert (pos.grad.abs().sum(dim=(1, 2)) > 0).all()  # every trajectory gets a gradient
    # exact robustness is piecewise linear in pos: the gradient matches finite differences
    with torch.no_grad():
        eps = 1e-7
        direction = torch.from_numpy(rng.normal(size=pos.shape))
        fd = (robustness(f, pos + eps * direction) - robustness(f, pos - eps * direction)) / (2 * eps)
    np.testing.assert_allclose(
        fd.numpy(), (pos.grad * direction).sum(dim=(1, 2)).numpy(), rtol=1e-5, atol=1e-6
    )
