"""Robustness on tiny traces, with the expected values worked out by hand.

Most traces move along the x axis only: ``pos[0, t] = (xs[t], 0)``. With the atom
``P = box(0, 0, 2)`` the margin is ``1 - max(|x|, |0|) = 1 - |x|``, which makes it easy to
write any signal we want.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import torch

from ablate.stl import (
    Always,
    And,
    Box,
    Circle,
    Cube,
    Eventually,
    Not,
    Or,
    Sphere,
    TrueF,
    Until,
    parse,
    robustness,
    signal,
)

INF = math.inf


def along_x(xs, dtype=torch.float64) -> torch.Tensor:
    """(1, L, 2) trace at (xs[t], 0)."""
    xs = torch.tensor(xs, dtype=dtype)
    return torch.stack([xs, torch.zeros_like(xs)], -1).unsqueeze(0)


def points(*pts, dtype=torch.float64) -> torch.Tensor:
    """(1, L, d) trace through the given points."""
    return torch.tensor([pts], dtype=dtype)


def check(formula, pos, expected, tau=None):
    got = signal(formula, pos, tau=tau)
    assert got.shape == (pos.shape[0], pos.shape[1])
    np.testing.assert_allclose(got[0].numpy(), np.array(expected, dtype=np.float64), rtol=0, atol=1e-12)


P = Box(0, 0, 2)  # margin 1 - |x| on the x axis
# xs = [3, 0.5, 2, 0, 1.5, 4]  ->  P = 1 - |x| = [-2, 0.5, -1, 1, -0.5, -3]
XS = [3, 0.5, 2, 0, 1.5, 4]
P_SIG = [-2, 0.5, -1, 1, -0.5, -3]


# ----------------------------------------------------------------------------- atoms


def test_circle_margin_inside_and_outside():
    c = Circle(2, 0, 1.5)
    # pos (t, 0), t = 0..4: 1.5 - |t - 2| = [1.5-2, 1.5-1, 1.5-0, 1.5-1, 1.5-2]
    check(c, along_x([0, 1, 2, 3, 4]), [-0.5, 0.5, 1.5, 0.5, -0.5])


def test_circle_uses_euclidean_distance():
    # point (0.6, 0.8) is at L2 distance 1 from the origin: 2 - 1 = 1
    # point (3, 4) is at distance 5: 2 - 5 = -3
    check(Circle(0, 0, 2), points((0.6, 0.8), (3.0, 4.0)), [1.0, -3.0])


def test_box_margin_uses_linf_distance():
    b = Box(0, 0, 2)
    # (0.6, 0.8): side/2 - max(0.6, 0.8) = 1 - 0.8 = 0.2 (an L2 margin would give 1 - 1 = 0)
    # (0.5, -0.25): 1 - 0.5 = 0.5 ;  (-3, 1): 1 - 3 = -2 ;  (0.9, 1.2): 1 - 1.2 = -0.2
    check(b, points((0.6, 0.8), (0.5, -0.25), (-3.0, 1.0), (0.9, 1.2)), [0.2, 0.5, -2.0, -0.2])


def test_box_off_center():
    b = Box(1, 0.5, 3)
    # pos (t, 0): 1.5 - max(|t - 1|, 0.5):
    # t=0: 1.5-1=0.5, t=1: 1.5-0.5=1, t=2: 1.5-1=0.5, t=3: 1.5-2=-0.5, t=4: 1.5-3=-1.5
    check(b, along_x([0, 1, 2, 3, 4]), [0.5, 1.0, 0.5, -0.5, -1.5])


def test_sphere_margin():
    s = Sphere(1, 2, 2, 3)
    # (0,0,0): 3 - sqrt(1+4+4) = 3 - 3 = 0 ; (1,2,3): 3 - 1 = 2 ; (1,6,5): 3 - sqrt(0+16+9) = -2
    check(s, points((0, 0, 0), (1, 2, 3), (1, 6, 5)), [0.0, 2.0, -2.0])


def test_cube_margin():
    c = Cube(0, 0, 0, 4)
    # side/2 - L_inf: (1,-3,0.5): 2 - 3 = -1 ; (1,1.5,-0.5): 2 - 1.5 = 0.5 ; (0,0,-2.5): 2-2.5=-0.5
    check(c, points((1, -3, 0.5), (1, 1.5, -0.5), (0, 0, -2.5)), [-1.0, 0.5, -0.5])


def test_2d_atom_ignores_z_on_3d_positions():
    # circle(0,0,2) at (0.6, 0.8, z) is 2 - 1 = 1 whatever z is
    check(Circle(0, 0, 2), points((0.6, 0.8, 100.0), (0.6, 0.8, -7.0)), [1.0, 1.0])


def test_true_is_plus_infinity():
    check(TrueF(), along_x([0, 1, 2]), [INF, INF, INF])
    # And with true is the other operand; Or with true is +inf
    check(And((TrueF(), P)), along_x(XS), P_SIG)
    check(Or((P, TrueF())), along_x(XS), [INF] * 6)


def test_atom_dimension_mismatch_raises():
    with pytest.raises(ValueError, match="3-D"):
        signal(Sphere(0, 0, 0, 1), along_x([0, 1]))
    with pytest.raises(ValueError, match="3-D"):
        robustness(Eventually(0, 1, Cube(0, 0, 0, 1)), along_x([0, 1]))


# ----------------------------------------------------------------------------- boolean


def test_not():
    # -P = [2, -0.5, 1, -1, 0.5, 3]
    check(Not(P), along_x(XS), [2, -0.5, 1, -1, 0.5, 3])
    check(Not(Not(P)), along_x(XS), P_SIG)


Q = Circle(1, 0, 1)  # 1 - |x - 1|, xs = XS -> [1-2, 1-0.5, 1-1, 1-1, 1-0.5, 1-3] = [-1, .5, 0, 0, .5, -2]
R = Box(2, 0, 1)  # 0.5 - |x - 2| -> [.5-1, .5-1.5, .5-0, .5-2, .5-.5, .5-2] = [-.5, -1, .5, -1.5, 0, -1.5]


def test_atoms_q_r():
    check(Q, along_x(XS), [-1, 0.5, 0, 0, 0.5, -2])
    check(R, along_x(XS), [-0.5, -1, 0.5, -1.5, 0, -1.5])


def test_and_three_operands():
    # min(P, Q, R) per step:
    # t0 min(-2,-1,-.5)=-2 ; t1 min(.5,.5,-1)=-1 ; t2 min(-1,0,.5)=-1
    # t3 min(1,0,-1.5)=-1.5 ; t4 min(-.5,.5,0)=-.5 ; t5 min(-3,-2,-1.5)=-3
    check(And((P, Q, R)), along_x(XS), [-2, -1, -1, -1.5, -0.5, -3])


def test_or_three_operands():
    # max(P, Q, R): t0 -.5 ; t1 .5 ; t2 .5 ; t3 1 ; t4 .5 ; t5 -1.5
    check(Or((P, Q, R)), along_x(XS), [-0.5, 0.5, 0.5, 1, 0.5, -1.5])


def test_nested_and_equals_flat_and():
    pos = along_x(XS)
    np.testing.assert_array_equal(
        signal(And((And((P, Q)), R)), pos).numpy(), signal(And((P, Q, R)), pos).numpy()
    )


# ----------------------------------------------------------------------------- F and G


def test_eventually_with_offset_and_clipping():
    # F[1,2] P, P = [-2, .5, -1, 1, -.5, -3]:
    # t0 max(P1,P2)=max(.5,-1)=.5 ; t1 max(-1,1)=1 ; t2 max(1,-.5)=1 ; t3 max(-.5,-3)=-.5
    # t4 window [5,6] clipped to {5}: -3 ; t5 window [6,7] empty: -inf
    check(Eventually(1, 2, P), along_x(XS), [0.5, 1, 1, -0.5, -3, -INF])


def test_always_with_offset_and_clipping():
    # G[1,2] P: t0 min(.5,-1)=-1 ; t1 min(-1,1)=-1 ; t2 min(1,-.5)=-.5 ; t3 min(-.5,-3)=-3
    # t4 clipped to {5}: -3 ; t5 empty: +inf
    check(Always(1, 2, P), along_x(XS), [-1, -1, -0.5, -3, -3, INF])


def test_window_longer_than_trace():
    # F[0,10] at t=0 covers the whole (clipped) trace: max P = 1 ; G[0,10]: min P = -3
    pos = along_x(XS)
    assert robustness(Eventually(0, 10, P), pos).item() == 1.0
    assert robustness(Always(0, 10, P), pos).item() == -3.0
    # at every t the window is [t, L-1]: suffix max / min of P
    check(Eventually(0, 10, P), pos, [1, 1, 1, 1, -0.5, -3])
    check(Always(0, 10, P), pos, [-3, -3, -3, -3, -3, -3])


def test_window_entirely_past_the_end():
    pos = along_x(XS)  # L = 6, window [7, 9] never reaches the trace
    check(Eventually(7, 9, P), pos, [-INF] * 6)
    check(Always(7, 9, P), pos, [INF] * 6)
    assert robustness(Eventually(6, 6, P), pos).item() == -INF
    assert robustness(Always(6, 6, P), pos).item() == INF


def test_point_window():
    # F[2,2] P = P shifted by 2: [P2..P5, empty, empty] = [-1, 1, -.5, -3, -inf, -inf]
    check(Eventually(2, 2, P), along_x(XS), [-1, 1, -0.5, -3, -INF, -INF])


def test_nested_temporal():
    # G[0,1] F[1,2] P: F[1,2] P = [.5, 1, 1, -.5, -3, -inf]
    # t0 min(.5,1)=.5 ; t1 min(1,1)=1 ; t2 min(1,-.5)=-.5 ; t3 min(-.5,-3)=-3
    # t4 min(-3,-inf)=-inf ; t5 window {5}: -inf
    check(Always(0, 1, Eventually(1, 2, P)), along_x(XS), [0.5, 1, -0.5, -3, -INF, -INF])


# ----------------------------------------------------------------------------- Until

LEFT = Box(0, 0, 2)  # 1 - |x|
RIGHT = Circle(3, 0, 1)  # 1 - |x - 3|


def test_until_left_must_hold_at_t_prime():
    # xs = [0, 0.5, 3]: LEFT = [1, .5, -2], RIGHT = [1-3, 1-2.5, 1-0] = [-2, -1.5, 1]
    # LEFT U[0,2] RIGHT at t=0:
    #   t'=0: min(R0, L0) = min(-2, 1) = -2
    #   t'=1: min(R1, L0, L1) = min(-1.5, 1, .5) = -1.5
    #   t'=2: min(R2, L0, L1, L2) = min(1, 1, .5, -2) = -2   (LEFT fails exactly at t')
    #   max = -1.5   (excluding t' from the left side would give min(1, 1, .5) = .5 instead)
    # t=1: t'=1: min(-1.5, .5) = -1.5 ; t'=2: min(1, .5, -2) = -2 ; t'=3 past end -> -1.5
    # t=2: t'=2: min(1, -2) = -2
    check(Until(0, 2, LEFT, RIGHT), along_x([0, 0.5, 3]), [-1.5, -1.5, -2])


def test_until_zero_interval_is_and():
    # U[0,0]: min(right(t), left(t)) = And
    pos = along_x([0, 0.5, 3, 2.5])
    np.testing.assert_array_equal(
        signal(Until(0, 0, LEFT, RIGHT), pos).numpy(), signal(And((LEFT, RIGHT)), pos).numpy()
    )


def test_until_with_offset():
    left = Box(0, 0, 4)  # 2 - |x|
    right = Circle(1.5, 0, 1)  # 1 - |x - 1.5|
    xs = [0, 1.8, 0.3, 1.4, 1.6]
    # left  = [2, .2, 1.7, .6, .4]
    # right = [1-1.5, 1-.3, 1-1.2, 1-.1, 1-.1] = [-.5, .7, -.2, .9, .9]
    # left U[2,3] right:
    # t0: t'=2: min(-.2, min(2,.2,1.7)) = -.2 ; t'=3: min(.9, min(2,.2,1.7,.6)) = .2 -> .2
    #     (left at t=1, before the window opens, still caps it; F[2,3] right would be .9)
    # t1: t'=3: min(.9, min(.2,1.7,.6)) = .2 ; t'=4: min(.9, min(.2,1.7,.6,.4)) = .2 -> .2
    # t2: t'=4: min(.9, min(1.7,.6,.4)) = .4 ; t'=5 past the end -> .4
    # t3: t' in [5,6] past the end -> -inf ; t4: -inf
    check(Until(2, 3, left, right), along_x(xs), [0.2, 0.2, 0.4, -INF, -INF])
    assert robustness(Eventually(2, 3, right), along_x(xs)).item() == pytest.approx(0.9)


def test_until_empty_window():
    # window [7, 8] on L = 5 never reaches the trace: -inf everywhere
    check(Until(7, 8, LEFT, RIGHT), along_x([0, 0.5, 3, 2, 1]), [-INF] * 5)


def test_until_with_true_left_is_eventually():
    pos = along_x(XS)
    np.testing.assert_array_equal(
        signal(Until(1, 3, TrueF(), P), pos).numpy(), signal(Eventually(1, 3, P), pos).numpy()
    )


def test_parsed_formula_same_as_built():
    pos = along_x(XS)
    f = parse("F[1,2] box(0, 0, 2)")
    check(f, pos, [0.5, 1, 1, -0.5, -3, -INF])


def test_batch_dimension_is_independent():
    # two trajectories in one batch give the same values as evaluated alone
    pos = torch.cat([along_x(XS), along_x([0, 0.5, 3, 2, 1, 0])], 0)
    f = Until(0, 2, LEFT, Eventually(0, 1, RIGHT))
    both = signal(f, pos)
    np.testing.assert_array_equal(both[0].numpy(), signal(f, pos[:1])[0].numpy())
    np.testing.assert_array_equal(both[1].numpy(), signal(f, pos[1:])[0].numpy())
    np.testing.assert_array_equal(robustness(f, pos).numpy(), both[:, 0].numpy())


# ----------------------------------------------------------------------------- smooth mode


SMOOTH_FORMULAS = [
    Or((P, Q, R)),
    And((P, Q, R)),
    Eventually(1, 2, P),
    Always(1, 2, P),
    Always(0, 1, Eventually(1, 2, P)),
    Until(0, 2, Q, R),
    Until(2, 3, Not(R), Or((P, Q))),
    Eventually(7, 9, P),
    Always(7, 9, P),
    Until(7, 8, P, Q),
]


@pytest.mark.parametrize("f", SMOOTH_FORMULAS, ids=str)
def test_smooth_with_large_tau_is_close_to_exact(f):
    pos = along_x(XS)
    exact = signal(f, pos).numpy()
    smooth = signal(f, pos, tau=1e4).numpy()
    # log-sum-exp is within log(n)/tau of the hard max for each of a few nested levels
    np.testing.assert_allclose(smooth, exact, rtol=0, atol=1e-3)


def test_smooth_or_upper_bounds_exact_max():
    pos = along_x(XS)
    f = Or((P, Q, R))
    exact = signal(f, pos)
    for tau in (0.5, 1.0, 10.0):
        smooth = signal(f, pos, tau=tau)
        assert (smooth > exact).all()  # strictly: the operands are never all -inf
        assert (smooth <= exact + math.log(3) / tau + 1e-12).all()
    # by hand at t=0, tau=1: log(e^-2 + e^-1 + e^-0.5)
    assert signal(f, pos, tau=1.0)[0, 0].item() == pytest.approx(
        math.log(math.exp(-2) + math.exp(-1) + math.exp(-0.5)), abs=1e-12
    )


def test_smooth_and_lower_bounds_exact_min():
    pos = along_x(XS)
    f = And((P, Q, R))
    exact = signal(f, pos)
    smooth = signal(f, pos, tau=2.0)
    assert (smooth < exact).all()
    assert (smooth >= exact - math.log(3) / 2.0 - 1e-12).all()


def test_smooth_tau_decreasing_error():
    pos = along_x(XS)
    f = Always(0, 3, Or((P, Q)))
    exact = robustness(f, pos).item()
    errs = [abs(robustness(f, pos, tau=tau).item() - exact) for tau in (0.5, 1.0, 2.0, 4.0)]
    assert all(e1 > e2 for e1, e2 in zip(errs, errs[1:])), errs
    assert errs[0] > 0.1


GRAD_FORMULAS = [
    Or((P, Q, R)),
    Eventually(1, 4, P),  # clipped for t >= 2 (L = 6), only t = 0 asked here
    Always(0, 10, And((P, Q))),  # window longer than the trace
    And((Eventually(7, 9, P), Q)),  # an empty window inside an And
    Or((Always(7, 9, P), Q)),  # an empty (+inf) window inside an Or
    And((TrueF(), P, Q)),
    Or((TrueF(), P)),
    Until(2, 8, Q, R),  # clipped until
    Until(0, 3, And((TrueF(), Q)), Or((R, Eventually(3, 9, P)))),
    Always(0, 4, Until(1, 2, P, Or((Q, Always(2, 8, R))))),
    Until(3, 9, TrueF(), P),
]


@pytest.mark.parametrize("f", GRAD_FORMULAS, ids=str)
@pytest.mark.parametrize("tau", [None, 0.5, 10.0])
def test_smooth_gradients_are_finite(f, tau):
    pos = torch.cat([along_x(XS), along_x([0.2, 1.1, -0.4, 2.3, 0.7, 1.9])], 0)
    pos = (pos + torch.tensor([0.0, 0.1], dtype=torch.float64)).requires_grad_(True)
    rho = robustness(f, pos, tau=tau)
    rho.sum().backward()
    assert pos.grad is not None
    assert torch.isfinite(pos.grad).all(), pos.grad
    # whole-signal gradients as well (every time step, many windows clipped or empty)
    pos.grad = None
    sig = signal(f, pos, tau=tau)
    sig[torch.isfinite(sig)].sum().backward()
    assert torch.isfinite(pos.grad).all(), pos.grad


@pytest.mark.parametrize("tau", [None, 1.0])
def test_smooth_gradient_finite_when_until_window_is_past_the_end_for_some_t(tau):
    # Minimal case: F[0,2] (P U[1,1] Q) on L = 3 asks the Until for t = 0, 1, 2; at t = 2 its
    # window [3, 3] is past the end (-inf), yet the top-level value is finite:
    # xs = [0.5, 0.8, 2]: P = 1-|x| = [.5, .2, -1], Q = 1-|x-1| = [.5, .8, 0]
    # P U[1,1] Q: t0 min(Q1, P0, P1) = min(.8, .5, .2) = .2 ; t1 min(Q2, P1, P2) = -1 ; t2 -inf
    # F[0,2] = max(.2, -1, -inf) = .2 (exact)
    f = Eventually(0, 2, Until(1, 1, P, Q))
    pos = along_x([0.5, 0.8, 2.0]).requires_grad_(True)
    check(Until(1, 1, P, Q), pos.detach(), [0.2, -1.0, -INF])
    rho = robustness(f, pos, tau=tau)
    if tau is None:
        assert rho.item() == pytest.approx(0.2, abs=1e-12)
    assert math.isfinite(rho.item())
    rho.backward()
    assert torch.isfinite(pos.grad).all(), pos.grad


def test_smooth_gradient_is_nonzero_where_it_should_be():
    pos = along_x(XS).requires_grad_(True)
    robustness(Or((P, Q, R)), pos, tau=1.0).backward()
    # only t=0 matters; x0 = 3 lies right of every center, so every operand falls with x
    assert pos.grad[0, 0, 0].item() < 0
    assert (pos.grad[0, 1:] == 0).all()


@pytest.mark.parametrize("tau", [None, 1.0])
@pytest.mark.parametrize("atom", [Circle(0, 0, 1), Sphere(0, 0, 0, 1)], ids=str)
def test_gradient_finite_at_exact_center(atom, tau):
    # A position exactly on a circle's / sphere's center (e.g. a trajectory that starts at a
    # goal's center): the distance has no gradient there, but 0 is a valid subgradient and a
    # NaN would poison every parameter that the batch's loss reaches.
    pos = torch.zeros(1, 3, atom.dim, dtype=torch.float64, requires_grad=True)
    rho = robustness(Eventually(0, 2, atom), pos, tau=tau)
    # exact: r - 0 = 1 at every step ; smooth: log(3 e^(1 tau)) / tau = 1 + log(3) / tau
    assert rho.item() == pytest.approx(1.0 + (math.log(3) / tau if tau else 0.0), abs=1e-12)
    rho.sum().backward()
    assert torch.isfinite(pos.grad).all(), pos.grad


@pytest.mark.parametrize("tau", [0.0, -1.0, float("nan"), float("inf")])
def test_non_positive_or_infinite_tau_raises(tau):
    with pytest.raises(ValueError, match="positive temperature"):
        robustness(P, along_x(XS), tau=tau)
    with pytest.raises(ValueError, match="positive temperature"):
        signal(P, along_x(XS), tau=tau)


# ----------------------------------------------------------------------------- huge windows

HUGE_WINDOWS = [
    "F[0,{b}] circle(0, 0, 1)",
    "G[3,{b}] F[0,{b}] !box(0.5, 0, 1)",
    "circle(0, 0, 1.5) U[2,{b}] box(1, 1, 1)",
    "F[0,{b}] (G[1,{b}] circle(0, 0, 2) | circle(1, 1, 0.5) U[0,{b}] circle(0, 0, 1))",
]


@pytest.mark.parametrize("tau", [None, 2.0])
@pytest.mark.parametrize("text", HUGE_WINDOWS)
def test_window_bounds_past_the_trace_cost_what_the_trace_length_does(text, tau):
    # windows are clipped to the trace before anything is allocated: a bound of 1e12 on 65
    # steps (32 TB before) evaluates as the bound 64 does, to the bit, gradients included
    g = torch.Generator().manual_seed(0)
    pos = (torch.rand(4, 65, 2, generator=g, dtype=torch.float64) * 4 - 2).requires_grad_(True)
    start = time.perf_counter()
    outs = []
    for b in (10**12, 2 * 10**7, 64):
        f = parse(text.format(b=b))
        rho, sig = robustness(f, pos, tau=tau), signal(f, pos, tau=tau)
        (grad,) = torch.autograd.grad(rho.sum() + sig.sum(), pos)
        outs.append((rho.detach(), sig.detach(), grad))
    assert time.perf_counter() - start < 5
    for rho, sig, grad in outs[:2]:
        assert torch.equal(rho, outs[2][0]) and torch.equal(sig, outs[2][1]) and torch.equal(grad, outs[2][2])


# ----------------------------------------------------------------------------- bad inputs


def test_pos_must_be_3d():
    with pytest.raises(ValueError, match=r"\(B, L, d\).*\(6, 2\)"):
        robustness(P, along_x(XS)[0])
    with pytest.raises(ValueError, match=r"\(B, L, d\)"):
        signal(P, along_x(XS).unsqueeze(0))


def test_pos_must_have_steps():
    with pytest.raises(ValueError, match="L >= 1"):
        robustness(P, torch.zeros(2, 0, 2, dtype=torch.float64))


def test_pos_must_be_floating_point():
    with pytest.raises(TypeError, match="floating point"):
        robustness(P, torch.zeros(1, 3, 2, dtype=torch.int64))
    with pytest.raises(TypeError, match="floating point"):
        signal(P, torch.zeros(1, 3, 2, dtype=torch.int64))


def test_pos_must_be_a_tensor():
    with pytest.raises(TypeError, match="torch.Tensor.*ndarray"):
        robustness(P, np.zeros((1, 3, 2)))
    with pytest.raises(TypeError, match="torch.Tensor"):
        signal(P, [[[0.0, 0.0]]])


def test_float32_positions_give_float32_robustness():
    pos = along_x(XS, dtype=torch.float32)
    out = signal(Eventually(1, 2, P), pos)
    assert out.dtype == torch.float32
    np.testing.assert_allclose(out[0].numpy(), [0.5, 1, 1, -0.5, -3, -INF], rtol=0, atol=1e-6)
