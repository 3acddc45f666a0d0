"""Batched STL robustness (paper eq. 2), exact or smooth, with no Python loop over time.

Semantics: intervals are closed, in steps, relative to t, and clipped at the trace end; an
empty window gives -inf for ``F`` and ``U`` and +inf for ``G``; ``true`` is +inf; predicates are
signed margins (positive inside). Exact mode uses min/max; smooth mode replaces every min/max
over operands or time by a log-sum-exp with temperature ``tau`` (it tends to exact as tau grows).

Each node is evaluated only on the time steps its parents need: the top level needs t = 0
alone, ``F[a,b]`` asked for [lo, hi) asks its child for [lo+a, hi-1+b], and so on. So a
formula costs about as much as the parts of the trace its windows actually cover.
"""

from __future__ import annotations

import functools
import math
from functools import singledispatch
from typing import Sequence

import torch
from torch import Tensor

from ablate.stl.formula import (
    Always,
    And,
    Atom,
    Eventually,
    Formula,
    Not,
    Or,
    TrueF,
    Until,
)
from ablate.stl.margins import atom_margins, distinct_atoms

INF = float("inf")


class _Exact:
    """Hard min/max."""

    @staticmethod
    def max(x: Tensor, dim: int) -> Tensor:
        return x.amax(dim)

    @staticmethod
    def max_of(xs: list[Tensor]) -> Tensor:
        return functools.reduce(torch.maximum, xs)

    @staticmethod
    def min_of(xs: list[Tensor]) -> Tensor:
        return functools.reduce(torch.minimum, xs)

    @staticmethod
    def cummin(x: Tensor, dim: int) -> Tensor:
        return x.cummin(dim).values

    @staticmethod
    def window_max(x: Tensor, w: int) -> Tensor:
        return _sliding(x, w, torch.maximum, torch.amax)

    @staticmethod
    def window_min(x: Tensor, w: int) -> Tensor:
        return _sliding(x, w, torch.minimum, torch.amin)


def _sliding(x: Tensor, w: int, pair, reduce) -> Tensor:
    """Sliding ``pair``-reduction over windows of ``w``: (B, n + w - 1) -> (B, n), by
    doubling (m[t] covers x[t : t + k], k = 1, 2, 4, ...): O(n log w)."""
    n = x.shape[-1] - w + 1
    if n == 1:
        return reduce(x, -1, keepdim=True)
    k, m = 1, x
    while 2 * k <= w:
        m = pair(m[..., :-k], m[..., k:])
        k *= 2
    return pair(m[..., :n], m[..., w - k : w - k + n])


class _LogSumExp(torch.autograd.Function):
    """``logsumexp`` whose gradient is 0, not NaN, on rows with an infinite result.

    Infinite results (``true``, empty windows, padding) carry no gradient; torch's own
    backward gives NaN there, and NaN times a zero weight would still poison every finite
    input upstream."""

    @staticmethod
    def forward(ctx, y: Tensor, dim: int) -> Tensor:
        out = torch.logsumexp(y, dim, keepdim=True)
        ctx.save_for_backward(y, out)
        ctx.dim = dim
        return out.squeeze(dim)

    @staticmethod
    def backward(ctx, grad: Tensor):
        y, out = ctx.saved_tensors
        weights = (y - out).exp().nan_to_num(nan=0.0)  # inf - inf -> 0
        return grad.unsqueeze(ctx.dim) * weights, None


class _Smooth:
    """Log-sum-exp max: the soft max with temperature tau of x is ``logsumexp(tau x) / tau``.
    Every operator commutes with scaling, so the evaluation works on ``tau x`` throughout
    (predicates are scaled once) and divides by tau at the end."""

    @staticmethod
    def max(x: Tensor, dim: int) -> Tensor:
        return _LogSumExp.apply(x, dim)

    def max_of(self, xs: list[Tensor]) -> Tensor:
        return self.max(torch.stack(xs, -1), -1)

    def min_of(self, xs: list[Tensor]) -> Tensor:
        return -_LogSumExp.apply(-torch.stack(xs, -1), -1)

    @staticmethod
    def cummin(x: Tensor, dim: int) -> Tensor:
        # Same care as _LogSumExp: prefixes with an infinite result get no gradient.
        y = -x
        top = y.detach().cummax(dim).values
        ok = torch.isfinite(top)
        finite = torch.isfinite(y)
        # -inf entries become a finite value whose exp underflows to exactly 0 beside any
        # finite entry; prefixes with no finite entry, or with a +inf, are taken from ``top``.
        floor = torch.where(finite, y.detach(), INF).amin() - 1000.0
        y = torch.where(finite, y, torch.where(y > 0, 0.0, floor))
        out = torch.logcumsumexp(y, dim)
        return -torch.where(ok, out, top)

    @staticmethod
    def window_max(x: Tensor, w: int) -> Tensor:
        return _LogSumExp.apply(x.unfold(-1, w, 1), -1)

    @staticmethod
    def window_min(x: Tensor, w: int) -> Tensor:
        return -_LogSumExp.apply(-x.unfold(-1, w, 1), -1)


class _Eval:
    """What every node evaluation shares: the trace, the min/max flavour, and the scale
    of the signals (tau in smooth mode, see :class:`_Smooth`; 1 in exact mode)."""

    def __init__(self, margins: dict[Atom, Tensor], like: Tensor, tau: float | None) -> None:
        self.margins = margins  # atom -> (B, L), already times the scale
        self.like = like  # any (B, L) tensor of the right dtype and device
        self.length = like.shape[1]
        self.ops = _Exact() if tau is None else _Smooth()

    def full(self, n: int, value: float) -> Tensor:
        return self.like.new_full((self.like.shape[0], n), value)

    def clip(self, a: int, b: int, lo: int) -> int:
        """``b`` clipped to the trace: for t >= lo the windows [t+a, t+b] and [t+a, t+b']
        cover the same steps, so memory and time follow the trace length, not the bound
        (``F[0,1e12]`` on 65 steps allocates as ``F[0,64]``). Needs lo + a <= L - 1."""
        return min(b, self.length - 1 - lo)

    def window(self, node: Formula, a: int, b: int, lo: int, hi: int, largest: bool) -> Tensor:
        """Max (``largest``, for F) or min (for G) of ``node`` over [t+a, t+b], clipped at the
        trace end, for t in [lo, hi): (B, hi - lo). Empty windows give -inf (max), +inf (min)."""
        n, identity = hi - lo, (-INF if largest else INF)
        clo, chi = lo + a, min(hi - 1 + b, self.length - 1) + 1
        if clo >= chi:  # every window starts past the trace end
            return self.full(n, identity)
        b = self.clip(a, b, lo)
        x = _signal(node, self, clo, chi)
        pad = (hi - 1 + b + 1) - chi
        if pad:
            x = torch.cat([x, self.full(pad, identity)], dim=-1)
        window = self.ops.window_max if largest else self.ops.window_min
        return window(x, b - a + 1)


@singledispatch
def _signal(node: Formula, ev: _Eval, lo: int, hi: int) -> Tensor:
    """Robustness of ``node`` at times lo..hi-1: (B, hi - lo)."""
    raise TypeError(f"no robustness semantics for {type(node).__name__}")


@_signal.register
def _(node: TrueF, ev: _Eval, lo: int, hi: int) -> Tensor:
    return ev.full(hi - lo, INF)


@_signal.register
def _(node: Atom, ev: _Eval, lo: int, hi: int) -> Tensor:
    return ev.margins[node][:, lo:hi]


@_signal.register
def _(node: Not, ev: _Eval, lo: int, hi: int) -> Tensor:
    return -_signal(node.child, ev, lo, hi)


@_signal.register
def _(node: And, ev: _Eval, lo: int, hi: int) -> Tensor:
    return ev.ops.min_of([_signal(c, ev, lo, hi) for c in node.args])


@_signal.register
def _(node: Or, ev: _Eval, lo: int, hi: int) -> Tensor:
    return ev.ops.max_of([_signal(c, ev, lo, hi) for c in node.args])


@_signal.register
def _(node: Eventually, ev: _Eval, lo: int, hi: int) -> Tensor:
    return ev.window(node.child, node.a, node.b, lo, hi, largest=True)


@_signal.register
def _(node: Always, ev: _Eval, lo: int, hi: int) -> Tensor:
    return ev.window(node.child, node.a, node.b, lo, hi, largest=False)


@_signal.register
def _(node: Until, ev: _Eval, lo: int, hi: int) -> Tensor:
    # rho(t) = max_{j < w} min(right(t+a+j), min_{s in [t, t+a+j]} left(s)), t+a+j <= L-1.
    n, a = hi - lo, node.a
    end = min(hi - 1 + node.b, ev.length - 1) + 1  # last needed step + 1
    if lo + a >= end:
        return ev.full(n, -INF)
    b = ev.clip(a, node.b, lo)
    w, pad = b - a + 1, (hi - 1 + b + 1) - end
    right = _signal(node.right, ev, lo + a, end)
    right = torch.cat([right, ev.full(pad, -INF)], -1) if pad else right
    left = _signal(node.left, ev, lo, end)
    left = torch.cat([left, ev.full(pad, INF)], -1) if pad else left
    # min of left over [t, t+a] (always inside the padded trace), then running min beyond.
    head = ev.ops.window_min(left[:, : n + a], a + 1) if a else left[:, :n]
    running = ev.ops.cummin(left[:, a:].unfold(-1, w, 1), -1)  # (B, n, w)
    inner = ev.ops.min_of([running, head.unsqueeze(-1).expand_as(running)])
    terms = ev.ops.min_of([right.unfold(-1, w, 1), inner])
    return ev.ops.max(terms, -1)


# Formulas are evaluated in chunks whose atom margins hold at most this many numbers.
CHUNK_ELEMENTS = 1 << 22


def _evaluate(formulas: Sequence[Formula], pos: Tensor, tau: float | None, steps: int) -> list[Tensor]:
    """Robustness at steps 0..steps-1 of formula i on pos[i] (pos[0] if F = 1): list of (S, steps)."""
    if tau is not None and not (tau > 0 and math.isfinite(tau)):
        raise ValueError(f"smooth robustness needs a positive temperature (finite), got tau={tau}")
    scale = 1.0 if tau is None else float(tau)
    F, S, L = pos.shape[:3]
    # one (S, L) plane per coordinate, so margins read rows rather than strided columns
    axes = pos[..., :3].permute(0, 3, 1, 2).contiguous()  # (F, d, S, L)
    like = pos[0, :, :, 0]
    per_atom = axes.shape[1] * S * L
    outs: list[Tensor] = []
    start = 0
    while start < len(formulas):
        stop, atoms = start, 0
        while stop < len(formulas) and (stop == start or atoms * per_atom < CHUNK_ELEMENTS):
            atoms += len(distinct_atoms(formulas[stop]))
            stop += 1
        chunk_axes = axes if F == 1 else axes[start:stop]
        for f, margins in zip(formulas[start:stop], atom_margins(formulas[start:stop], chunk_axes, scale)):
            out = _signal(f, _Eval(margins, like, tau), 0, steps)
            outs.append(out if tau is None else out / scale)
        start = stop
    return outs


def signal(formula: Formula, pos: Tensor, tau: float | None = None) -> Tensor:
    """Robustness at every step: ``pos`` (B, L, d) -> (B, L)."""
    _check_pos(pos)
    return _evaluate([formula], pos[None], tau, pos.shape[1])[0]


def robustness(formula: Formula, pos: Tensor, tau: float | None = None) -> Tensor:
    """Robustness at t = 0: ``pos`` (B, L, d) -> (B,). Exact if ``tau`` is None."""
    _check_pos(pos)
    return _evaluate([formula], pos[None], tau, 1)[0][:, 0]


def batch_robustness(
    formulas: Sequence[Formula], pos: Tensor, tau: float | None = None
) -> Tensor:
    """Many formulas, each on its own trajectories: ``pos`` (F, S, L, d) -> (F, S).

    A single batch ``pos`` (S, L, d) is shared by every formula. Atom margins of many
    formulas are computed together, so small batches cost far less than F separate calls."""
    if not isinstance(pos, Tensor):
        raise TypeError(f"pos must be a torch.Tensor, got {type(pos).__name__}")
    if pos.dim() == 3:
        pos = pos[None]
    if pos.dim() != 4 or pos.shape[0] not in (1, len(formulas)):
        raise ValueError(
            f"batch_robustness: pos must be (F, S, L, d) with F = {len(formulas)} formulas, "
            f"got {tuple(pos.shape)}"
        )
    _check_pos(pos[0])
    if not formulas:
        return pos.new_zeros(0, pos.shape[1])
    return torch.stack([out[:, 0] for out in _evaluate(formulas, pos, tau, 1)])


def finite_or_lowest(rho: Tensor) -> Tensor:
    """Robustness as a ranking key, for argmax / topk / sort: NaN and +-inf become -inf, so a
    rollout that went non-finite (NaN states, a diverged trace) is never picked over a real
    score: (...) -> (...), same dtype. On finite traces +inf (``true``, an empty ``G``
    window) is the same for every sample of a formula, so turning it down changes no choice."""
    return torch.where(torch.isfinite(rho), rho, -INF)


def _check_pos(pos: Tensor) -> None:
    if not isinstance(pos, Tensor):
        raise TypeError(f"pos must be a torch.Tensor, got {type(pos).__name__}")
    if pos.dim() != 3 or pos.shape[1] == 0:
        raise ValueError(f"pos must be (B, L, d) with L >= 1, got {tuple(pos.shape)}")
    if not pos.is_floating_point():
        raise TypeError(f"pos must be floating point, got {pos.dtype}")
