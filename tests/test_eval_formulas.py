"""The evaluated formulas: operand shuffling (``eval.shuffle_operands``) keeps every robustness,
and the variants (shuffled, OOD) depend on the specification and ``eval.formula_seed`` only,
so every encoder, method and training seed is evaluated on the same formulas."""

from __future__ import annotations

import itertools

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import envs
from ablate.evaluate import EvalSpec, eval_formula, evaluate
from ablate.methods.base import Method, Plans
from ablate.stl import And, Or, parse, robustness
from ablate.stl.augment import augment, shuffle_operands
from ablate.stl.encode import sequence
from ablate.stl.reference import reference_robustness
from tests.strategies import formulas, trace


def _operand_orders(formula) -> list[tuple[str, ...]]:
    return [tuple(map(str, n.children)) for n in formula.walk() if isinstance(n, (And, Or))]


@settings(max_examples=60, deadline=None)
@given(formulas, st.integers(0, 2**31 - 1), st.integers(0, 10_000))
def test_a_shuffled_formula_has_the_original_robustness(f, shuffle_seed, trace_seed) -> None:
    g = shuffle_operands(And((f, Or((f, parse("circle(0, 0, 1)"))))), np.random.default_rng(shuffle_seed))
    f = And((f, Or((f, parse("circle(0, 0, 1)")))))
    pos = trace(trace_seed)
    assert torch.equal(robustness(g, pos), robustness(f, pos))  # exact: min/max are order-free
    for tau in (1.0, 10.0):
        torch.testing.assert_close(robustness(g, pos, tau=tau), robustness(f, pos, tau=tau))
        torch.testing.assert_close(reference_robustness(g, pos, tau), reference_robustness(f, pos, tau))


def canonical(formula):
    """``formula`` with the operands of every &/| node sorted: equal for any operand order."""
    children = tuple(canonical(c) for c in formula.children)
    if isinstance(formula, (And, Or)):
        children = tuple(sorted(children, key=str))
    return formula.with_children(children) if children else formula


def test_shuffling_permutes_operands_at_every_level_and_nothing_else() -> None:
    f = parse("(circle(0,0,1) | circle(1,0,1) | circle(2,0,1)) & F[0,5] (circle(3,0,1) & circle(4,0,1)) "
              "& G[0,9] !circle(5,0,1)")
    shuffled = [shuffle_operands(f, np.random.default_rng(s)) for s in range(40)]
    orders = {tuple(_operand_orders(g)) for g in shuffled}
    assert len(orders) > 10  # the orders at all three &/| nodes vary
    nested = {next(tuple(map(str, n.args)) for n in g.walk() if isinstance(n, Or)) for g in shuffled}
    assert nested == {tuple(map(str, p)) for p in itertools.permutations(f.args[0].args)}  # all 6 orders
    assert all(canonical(g) == canonical(f) for g in shuffled)  # the same formula, reordered


class Recorder(Method):
    """A method that plans nothing useful and records each formula it is given (and the token
    sequence a sequence encoder would read from it)."""

    name = "recorder"

    def __init__(self, env) -> None:
        self.env, self.seen = env, []

    def plan(self, formula, x0, generator, also_keep=None) -> Plans:
        self.seen.append((str(formula), sequence(formula)))
        u = torch.rand(4, self.env.horizon, self.env.control_dim, generator=generator) * 2 - 1
        states = self.env.rollout(x0[None].expand(4, -1), u)
        return Plans(u, states)


def _items(env, n: int = 6) -> list[EvalSpec]:
    from ablate.data.generate import sample_tasks

    tasks, _ = sample_tasks(env, 0, list(range(n)))
    return [EvalSpec(i, str(t.formula), i % 4, "val", np.asarray(t.x0, dtype=np.float32)) for i, t in enumerate(tasks)]


def _seen(env, items, **kwargs) -> list[str]:
    method = Recorder(env)
    evaluate(method, env, items, progress=False, **kwargs)
    return method.seen


def test_every_method_and_training_seed_sees_the_same_shuffled_and_ood_formulas() -> None:
    env = envs.make("linear")
    items = _items(env)
    for shuffle, ood in ((True, 0), (False, 3), (True, 3)):
        runs = [_seen(env, items, ood=ood, seed=seed, shuffle=shuffle) for seed in (0, 1, 7)]
        first = [text for text, _ in runs[0]]
        assert all([text for text, _ in run] == first for run in runs[1:])  # training seed: no effect
        assert all(torch.equal(a[1], b[1]) for run in runs[1:] for a, b in zip(runs[0], run))  # same tokens
        if shuffle:
            assert first != [it.formula for it in items]  # something was shuffled
    plain = [text for text, _ in _seen(env, items, seed=3)]
    assert plain == [str(parse(it.formula)) for it in items]  # the default: the generator's order


def test_the_formula_seed_changes_the_variants_and_shuffling_comes_after_the_ood_copies() -> None:
    env = envs.make("linear")
    items = _items(env)
    zero = [str(eval_formula(it, 3, True, 0)) for it in items]
    one = [str(eval_formula(it, 3, True, 1)) for it in items]
    assert zero != one
    assert zero == [str(eval_formula(it, 3, True, 0)) for it in items]  # a function of its inputs
    for it in items:  # the OOD copies are drawn first, the same with or without the shuffle
        copied, shuffled = eval_formula(it, 3, False, 0), eval_formula(it, 3, True, 0)
        assert copied.num_nodes > parse(it.formula).num_nodes
        assert canonical(shuffled) == canonical(copied)
    assert any(_operand_orders(eval_formula(it, 3, True, 0)) != _operand_orders(eval_formula(it, 3, False, 0))
               for it in items)


def test_the_graph_encoder_is_blind_to_operand_order_and_a_sequence_encoder_is_not() -> None:
    """Why shuffling matters for the comparison: the reference GCN (mean readout, sum over
    children) gives a shuffled formula the embedding of the original, to float rounding;
    the GRU reads the operands in order, so the same shuffle moves its embedding."""
    import encoders
    from ablate.config import compose, group_kwargs

    text = ("(F[0,20] circle(1, 2, 0.5) & G[0,63] !box(0, 0, 1) & F[30,50] circle(-2, 1, 0.4)) | "
            "(G[10,40] !circle(0, 0, 0.8) & F[5,60] box(2, -2, 0.6))")
    f = parse(text)
    g = shuffle_operands(f, np.random.default_rng(3))
    assert str(g) != str(f)
    change = {}
    for name in ("gcn", "gru"):
        torch.manual_seed(0)
        cfg = compose(["protocol=paper", f"encoder={name}", "encoder.hidden=32", "encoder.out_dim=32"])
        encoder = encoders.make(name, **group_kwargs(cfg.encoder)).eval()
        with torch.no_grad():
            a, b = (encoder(encoder.collate([encoder.featurize(h)])) for h in (f, g))
        change[name] = float((a - b).abs().max() / a.abs().max())
    assert change["gcn"] < 1e-5 and change["gru"] > 1e-2, change
