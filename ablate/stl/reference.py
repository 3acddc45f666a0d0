"""The reference code's smooth robustness (mengyuest/TeLoGraF, ``stl_d_lib.py``), the score its
evaluation decides success by: ``reference_robustness(formula, pos, tau) > 0``.

Where it differs from :mod:`ablate.stl.robustness` (the paper's semantics, exactly):

- every min/max, over operands and over time, is a log-sum-exp with temperature ``tau``
  (``logsumexp(tau x) / tau``), an upper bound on the max, so a near miss can count as a hit;
- predicates are squared: ``r^2 - ||p - c||^2`` (circle/sphere; box/cube: the inscribed
  ball, ``(side/2)^2 - ||p - c||^2``; callers map their regions first, see
  :mod:`ablate.paper_score`);
- time windows are Python slices: ``F[a,b]`` at t reads steps ``t+a .. min(t+b, L) - 1`` (``b``
  excluded), and an empty window gives ``EMPTY`` (-100000) for ``F`` and ``G`` alike;
- ``l U[a,b] r`` is ``UntimedUntil(l, r)`` when a = 0 (``b`` ignored), else
  ``F[a,b] r & G[0,a] UntimedUntil(l, r)``; with ``until1`` (the reference's mazes) it is
  ``UntimedUntil(l, r) | G[a,b] l``: it also holds when ``r`` never occurs and ``l`` holds
  throughout. ``UntimedUntil`` at t is the soft max over t' >= t of the soft min of r(t')
  and of l over steps 0..t' (the reference's running minimum starts at step 0, not at t).

Only the value at t = 0 is returned; each node is evaluated on the steps its parents read.
"""

from __future__ import annotations

from functools import singledispatch

import torch
from torch import Tensor

from ablate.stl.formula import Always, And, Atom, Box, Cube, Eventually, Formula, Not, Or, TrueF, Until

EMPTY = -100000.0  # the reference's value of a window with no step (F and G)
CHUNK = 1 << 22  # at most this many window entries are reduced at once


class _Ctx:
    def __init__(self, pos: Tensor, tau: float, until1: bool) -> None:
        self.pos, self.tau, self.until1 = pos, tau, until1
        self.length = pos.shape[1]

    def soft_max(self, x: Tensor, dim: int) -> Tensor:
        return torch.logsumexp(x * self.tau, dim) / self.tau

    def soft_min(self, x: Tensor, dim: int) -> Tensor:
        return -self.soft_max(-x, dim)

    def full(self, n: int, value: float) -> Tensor:
        return self.pos.new_full((self.pos.shape[0], n), value)


@singledispatch
def _sig(node: Formula, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    """The reference's robustness of ``node`` at steps lo..hi-1: (B, hi - lo)."""
    raise TypeError(f"no reference semantics for {type(node).__name__}")


@_sig.register
def _(node: TrueF, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    return ctx.full(hi - lo, float("inf"))


@_sig.register
def _(node: Atom, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    if ctx.pos.shape[-1] < node.dim:
        raise ValueError(f"{node.kind} needs {node.dim}-D positions, got d = {ctx.pos.shape[-1]}")
    radius = node.size / 2 if isinstance(node, (Box, Cube)) else node.size
    diff = ctx.pos[:, lo:hi, : node.dim] - ctx.pos.new_tensor(node.center)
    return radius**2 - diff.square().sum(-1)


@_sig.register
def _(node: Not, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    return -_sig(node.child, ctx, lo, hi)


@_sig.register
def _(node: And, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    return ctx.soft_min(torch.stack([_sig(c, ctx, lo, hi) for c in node.args], -1), -1)


@_sig.register
def _(node: Or, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    return ctx.soft_max(torch.stack([_sig(c, ctx, lo, hi) for c in node.args], -1), -1)


def _window(child: Formula, a: int, b: int, ctx: _Ctx, lo: int, hi: int, largest: bool) -> Tensor:
    """Soft max (``largest``) or min of ``child`` over steps [t+a, min(t+b, L)) for t in
    [lo, hi): (B, hi - lo); ``EMPTY`` where that slice holds no step."""
    L, n = ctx.length, hi - lo
    if a >= b or lo + a >= L:
        return ctx.full(n, EMPTY)
    clo, chi = lo + a, min(hi - 1 + b, L)
    w = min(b - a, L)
    x = _sig(child, ctx, clo, chi)
    fill = float("-inf") if largest else float("inf")
    pad = n + w - 1 - x.shape[1]
    if pad > 0:
        x = torch.cat([x, ctx.full(pad, fill)], -1)
    windows = x.unfold(-1, w, 1)[:, :n]  # (B, n, w): step t's window starts at t + a
    reduce = ctx.soft_max if largest else ctx.soft_min
    step = max(1, CHUNK // max(1, x.shape[0] * w))
    out = torch.cat([reduce(windows[:, j : j + step], -1) for j in range(0, n, step)], -1)
    valid = torch.arange(lo, hi, device=x.device) + a < L
    return torch.where(valid, out, EMPTY)


@_sig.register
def _(node: Eventually, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    return _window(node.child, node.a, node.b, ctx, lo, hi, largest=True)


@_sig.register
def _(node: Always, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    return _window(node.child, node.a, node.b, ctx, lo, hi, largest=False)


def _untimed_until(left: Formula, right: Formula, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    ls, rs = _sig(left, ctx, 0, ctx.length), _sig(right, ctx, 0, ctx.length)
    inf_ls = -torch.logcumsumexp(-ls * ctx.tau, 1) / ctx.tau  # soft min of l over steps 0..t'
    both = ctx.soft_min(torch.stack([rs, inf_ls], -1), -1)
    scores = torch.logcumsumexp(both.flip(1) * ctx.tau, 1).flip(1) / ctx.tau  # soft max over t' >= t
    return scores[:, lo:hi]


class _Untimed(Formula):
    """``UntimedUntil(left, right)`` as a node, so a window can read it."""

    def __init__(self, left: Formula, right: Formula) -> None:
        self.left, self.right = left, right


@_sig.register
def _(node: _Untimed, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    return _untimed_until(node.left, node.right, ctx, lo, hi)


@_sig.register
def _(node: Until, ctx: _Ctx, lo: int, hi: int) -> Tensor:
    untimed = _untimed_until(node.left, node.right, ctx, lo, hi)
    if ctx.until1:
        held = _window(node.left, node.a, node.b, ctx, lo, hi, largest=False)
        return ctx.soft_max(torch.stack([untimed, held], -1), -1)
    if node.a == 0:
        return untimed
    reach = _window(node.right, node.a, node.b, ctx, lo, hi, largest=True)
    kept = _window(_Untimed(node.left, node.right), 0, node.a, ctx, lo, hi, largest=False)
    return ctx.soft_min(torch.stack([reach, kept], -1), -1)


def reference_robustness(formula: Formula, pos: Tensor, tau: float, until1: bool = False) -> Tensor:
    """The reference's smooth robustness at t = 0: ``pos`` (B, L, d) -> (B,), in ``pos``'s dtype.
    ``tau``: its temperature (10 Linear/Dubins, 5000 mazes, 500 Panda there); ``until1``:
    Until as ``UntimedUntil(l, r) | G[a,b] l`` (its mazes)."""
    if not isinstance(pos, Tensor) or pos.dim() != 3 or pos.shape[1] == 0 or not pos.is_floating_point():
        raise ValueError(f"pos must be a floating-point (B, L, d) tensor with L >= 1, got "
                         f"{tuple(pos.shape) if isinstance(pos, Tensor) else type(pos).__name__}")
    if not (isinstance(tau, (int, float)) and 0 < tau < float("inf")):
        raise ValueError(f"the reference's robustness needs a positive, finite temperature, got tau={tau!r}")
    return _sig(formula, _Ctx(pos, float(tau), until1), 0, 1)[:, 0]
