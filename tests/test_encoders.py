"""Encoders: every registry member builds, encodes and backpropagates a batch, batches exactly
like it encodes alone, and has the symmetries its structure promises; TreeLSTM against a
recursive reference; featurization is pure and CPU-only."""

from __future__ import annotations

import dataclasses
import functools
import random
import socket

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import formulas

from ablate.stl import (
    Always,
    And,
    Box,
    Circle,
    Eventually,
    Formula,
    Not,
    Or,
    Sphere,
    TrueF,
    Until,
)
from ablate.stl.encode import node_features
from encoders import ENCODERS, Encoder, make, to_device

NAMES = sorted(ENCODERS)
INVARIANT = ["gcn", "gat", "gin", "graph_transformer", "goal", "treelstm", "treelstm_hop"]  # set/tree models: And/Or operand order is irrelevant
ORDERED = ["gru", "transformer"]  # sequence models read the infix order

A, B, C = Circle(1, 2, 0.5), Box(-1, 0, 1), Circle(2, -2, 0.75)
S = Sphere(0.5, -0.5, 1.5, 0.25)
THREE = [
    Until(0, 5, Not(B), A),  # Until
    Eventually(0, 10, Always(0, 3, And((A, Not(B))))),  # nested F / G
    Or((A, B, Eventually(2, 4, C))),  # 3-ary Or
]
LONG = And((Eventually(0, 9, A), Always(0, 9, Not(B)), Or((C, Until(1, 4, A, Not(C))))))
MIXED = And((Eventually(0, 5, A), Always(0, 8, Not(B)), Or((B, C, Not(A)))))
MIXED_PERMUTED = And((Or((Not(A), C, B)), Eventually(0, 5, A), Always(0, 8, Not(B))))


@functools.cache
def small(name: str) -> Encoder:
    """A small encoder in eval mode, shared by the tests that only run it without gradients."""
    torch.manual_seed(0)
    return make(name, hidden=32, out_dim=16).eval()


def embed(enc: Encoder, fs: list[Formula]) -> torch.Tensor:
    with torch.no_grad():
        return enc.embed(fs)


def tensors(obj) -> list[torch.Tensor]:
    """Every tensor inside a featurized item or batch (tensor, PyG data, dataclass, tuple)."""
    if isinstance(obj, torch.Tensor):
        return [obj]
    if dataclasses.is_dataclass(obj):
        return [t for f in dataclasses.fields(obj) for t in tensors(getattr(obj, f.name))]
    if isinstance(obj, (tuple, list)):
        return [t for o in obj for t in tensors(o)]
    if hasattr(obj, "items"):  # PyG Data / Batch, dict
        return [t for _, v in obj.items() for t in tensors(v)]
    return []


def permute(f: Formula, rnd: random.Random) -> Formula:
    """``f`` with the operands of every And / Or shuffled, recursively."""
    kids = tuple(permute(c, rnd) for c in f.children)
    if isinstance(f, (And, Or)):
        kids = tuple(rnd.sample(kids, len(kids)))
    return f.with_children(kids) if kids else f


# ----------------------------------------------------------------------------- registry


def test_registry_has_the_five_encoders_and_names_match_files() -> None:
    assert {"gcn", "goal", "gru", "transformer", "treelstm"} <= set(ENCODERS)
    for name, cls in ENCODERS.items():
        assert cls.name == name and cls.__module__ == f"encoders.{name}"
        assert cls.__name__.endswith("Encoder") and issubclass(cls, Encoder)


def test_unknown_name_lists_the_choices() -> None:
    with pytest.raises(ValueError, match="nope") as err:
        make("nope")
    assert all(name in str(err.value) for name in NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_builds_with_defaults_and_small_sizes(name: str) -> None:
    enc = make(name)
    assert enc.out_dim == 256
    assert embed(enc.eval(), THREE).shape == (3, 256)
    assert small(name).out_dim == 16


def test_defaults_follow_the_paper() -> None:
    gcn, gru, tf, tree = make("gcn"), make("gru"), make("transformer"), make("treelstm")
    assert [c.out_channels for c in gcn.convs] == [256] * 4 and gcn.convs[0].in_channels == 8
    assert (gru.gru.hidden_size, gru.gru.num_layers, gru.gru.input_size) == (256, 4, 14)
    cfg = tf.bert.config
    assert (cfg.hidden_size, cfg.num_attention_heads, cfg.intermediate_size) == (256, 2, 512)
    assert 2 <= cfg.num_hidden_layers <= 4 and tf.bert.pooler is None
    assert tree.hidden == 256


def test_transformer_attention_implementations_agree() -> None:
    torch.manual_seed(0)
    eager = make("transformer", hidden=32, heads=2, layers=2, ffn=64)
    sdpa = make("transformer", hidden=32, heads=2, layers=2, ffn=64, attention="sdpa")
    sdpa.load_state_dict(eager.state_dict())
    assert (eager.bert.config._attn_implementation, sdpa.bert.config._attn_implementation) == ("eager", "sdpa")
    fs = [*THREE, LONG]  # different lengths: the padding mask matters
    torch.testing.assert_close(embed(eager.eval(), fs), embed(sdpa.eval(), fs), rtol=1e-5, atol=1e-5)


def test_transformer_builds_without_network(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args, **kwargs):
        raise OSError("network access attempted")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    enc = make("transformer", hidden=32, heads=2, layers=2, ffn=64)
    assert torch.isfinite(embed(enc.eval(), THREE)).all()


# ----------------------------------------------------------------------------- forward, backward


@pytest.mark.parametrize("name", NAMES)
def test_forward_and_gradients(name: str) -> None:
    torch.manual_seed(1)
    enc = make(name, hidden=32, out_dim=16)
    out = enc.embed(THREE)
    assert out.shape == (3, 16) and torch.isfinite(out).all()
    (out * torch.randn_like(out)).sum().backward()
    params = [(n, p) for n, p in enc.named_parameters() if p.requires_grad]
    for n, p in params:
        assert p.grad is None or torch.isfinite(p.grad).all(), n
    nonzero = [n for n, p in params if p.grad is not None and p.grad.abs().sum() > 0]
    assert len(nonzero) >= 0.8 * len(params), sorted({n for n, _ in params} - set(nonzero))


@pytest.mark.parametrize("name", NAMES)
def test_a_formula_embeds_the_same_in_a_batch_and_alone(name: str) -> None:
    enc = small(name)
    fs = [*THREE, LONG, TrueF(), A]  # different lengths, so padding / offsets matter
    batched = embed(enc, fs)
    backwards = embed(enc, fs[::-1]).flip(0)
    for k, f in enumerate(fs):
        torch.testing.assert_close(batched[k], embed(enc, [f])[0], atol=1e-5, rtol=0)
    torch.testing.assert_close(batched, backwards, atol=1e-5, rtol=0)
    assert (batched[0] - batched[2]).abs().max() > 1e-4  # different formulas, different outputs


@pytest.mark.parametrize("name", NAMES)
def test_to_device_moves_every_tensor(name: str) -> None:
    enc = small(name)
    batch = to_device(enc.collate([enc.featurize(f) for f in THREE]), "meta")
    assert tensors(batch) and all(t.device.type == "meta" for t in tensors(batch))


# ----------------------------------------------------------------------------- symmetries


@pytest.mark.parametrize("name", INVARIANT)
def test_operand_order_does_not_matter_hand_example(name: str) -> None:
    assert MIXED != MIXED_PERMUTED
    out = embed(small(name), [MIXED, MIXED_PERMUTED])
    torch.testing.assert_close(out[0], out[1], atol=1e-5, rtol=0)


@settings(max_examples=10, deadline=None)
@given(formulas, st.randoms(use_true_random=False))
def test_operand_order_does_not_matter_random(f: Formula, rnd: random.Random) -> None:
    g = permute(f, rnd)
    for name in INVARIANT:
        out = embed(small(name), [f, g])
        torch.testing.assert_close(out[0], out[1], atol=1e-5, rtol=0, msg=f"{name}: {f} vs {g}")


@pytest.mark.parametrize("name", ORDERED)
def test_sequence_models_are_order_sensitive(name: str) -> None:
    out = embed(small(name), [MIXED, MIXED_PERMUTED])
    assert (out[0] - out[1]).abs().max() > 1e-4


# ----------------------------------------------------------------------------- TreeLSTM oracle


def treelstm_reference(enc: Encoder, formula: Formula) -> torch.Tensor:
    """Child-sum TreeLSTM by plain recursion over the formula, in float64, from the module's
    own weights: -> (out_dim,)."""
    W = {k: v.detach().double() for k, v in enc.state_dict().items()}
    W_iou, b_iou, U_iou = W["iou_x.weight"], W["iou_x.bias"], W["iou_h.weight"]
    W_f, b_f, U_f = W["f_x.weight"], W["f_x.bias"], W["f_h.weight"]

    def cell(node: Formula, is_left: bool) -> tuple[torch.Tensor, torch.Tensor]:
        kids = [cell(c, isinstance(node, Until) and k == 0) for k, c in enumerate(node.children)]
        x = torch.tensor(node_features(node, is_left), dtype=torch.float64)
        h_tilde = sum((h for h, _ in kids), torch.zeros(enc.hidden, dtype=torch.float64))
        i, o, u = (W_iou @ x + b_iou + U_iou @ h_tilde).chunk(3)
        c = torch.sigmoid(i) * torch.tanh(u)
        for h_k, c_k in kids:
            c = c + torch.sigmoid(W_f @ x + b_f + U_f @ h_k) * c_k
        return torch.sigmoid(o) * torch.tanh(c), c

    h_root, _ = cell(formula, False)
    return W["readout.weight"] @ h_root + W["readout.bias"]


def test_treelstm_matches_a_recursive_reference() -> None:
    torch.manual_seed(2)
    enc = make("treelstm", hidden=24, out_dim=8)
    for p in enc.parameters():  # larger weights than the default init, so every term matters
        torch.nn.init.normal_(p, std=0.5)
    fs = [*THREE, LONG, MIXED, A]
    batch = enc.collate([enc.featurize(f) for f in fs])
    assert len(batch.levels) == max(f.depth for f in fs)  # one step per height, not per node
    with torch.no_grad():
        out = enc(batch)
    expected = torch.stack([treelstm_reference(enc, f) for f in fs]).float()
    torch.testing.assert_close(out, expected, atol=1e-5, rtol=0)


# ----------------------------------------------------------------------------- featurization


@pytest.mark.parametrize("name", NAMES)
def test_featurize_is_pure_and_on_the_cpu(name: str) -> None:
    cls = ENCODERS[name]  # static: no instance, hence no parameters, involved
    for f in [*THREE, TrueF()]:
        first, second = tensors(cls.featurize(f)), tensors(cls.featurize(f))
        assert first and all(t.device.type == "cpu" for t in first)
        assert len(first) == len(second)
        assert all(torch.equal(a, b) for a, b in zip(first, second, strict=True))


def test_goal_rows_are_the_distinct_atoms_with_obstacle_flags() -> None:
    f = And((
        Eventually(0, 5, A),
        Always(0, 9, Not(B)),
        Always(0, 9, Not(S)),
        Or((Not(C), Eventually(1, 2, A))),
        Not(Not(C)),  # C appears positively here, so it is a goal
    ))
    rows = ENCODERS["goal"].featurize(f)
    expected = torch.tensor([
        [1, 2, -1, 0.5, 0],  # A: goal, 2-D (z = -1), listed once although used twice
        [-1, 0, -1, 1, 1],  # B: obstacle, side 1 in the size slot
        [0.5, -0.5, 1.5, 0.25, 1],  # S: obstacle, 3-D
        [2, -2, -1, 0.75, 0],  # C: goal
    ])
    assert rows.shape == (4, 5)
    # row order is not part of the contract: compare as sets of rows
    assert sorted(map(tuple, rows.tolist())) == sorted(map(tuple, expected.tolist()))


def test_goal_encoder_handles_a_formula_without_atoms() -> None:
    enc = small("goal")
    assert ENCODERS["goal"].featurize(TrueF()).shape == (0, 5)
    out = embed(enc, [TrueF(), A])
    assert torch.isfinite(out).all()
    with torch.no_grad():  # the empty set gets the learned empty embedding
        torch.testing.assert_close(out[0], enc.readout(enc.empty))
    assert (out[0] - out[1]).abs().max() > 1e-4


def test_gru_padded_run_is_the_packed_run():
    """Under autocast the GRU runs over the padded batch and reads each sequence's last token:
    the same state as the packed run (fp32: to rounding), and that is the path autocast takes."""
    torch.manual_seed(0)
    enc = make("gru", hidden=32, out_dim=16)
    tokens, lengths = enc.collate([enc.featurize(f) for f in [*THREE, LONG, MIXED]])
    assert len(set(lengths.tolist())) > 1  # padding is present
    torch.testing.assert_close(enc.last_padded(tokens, lengths), enc.last_packed(tokens, lengths),
                               rtol=1e-5, atol=1e-6)
    with torch.autocast("cpu", torch.bfloat16):
        assert torch.equal(enc((tokens, lengths)), enc.readout(enc.last_padded(tokens, lengths)))
    assert torch.equal(enc((tokens, lengths)), enc.readout(enc.last_packed(tokens, lengths)))


def imported_modules(folder: str) -> dict[str, set[str]]:
    """File -> the modules its import statements name (``from a.b import c`` -> ``a.b``)."""
    import ast
    from pathlib import Path

    out = {}
    for path in sorted((Path(__file__).parents[1] / folder).glob("*.py")):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names.add(node.module)
        out[path.name] = names
    return out


def test_encoders_import_nothing_of_ablate_but_stl_and_the_registry_and_no_backbones() -> None:
    """House rule (#21): encoders sit below the planner; they may read ``ablate.stl`` and the
    registry helper ``ablate.registry`` only (their batching helpers live in
    :mod:`encoders.collate`), and never ``backbones``."""
    for name, modules in imported_modules("encoders").items():
        for module in modules:
            top = module.split(".")[0]
            assert top != "backbones", f"encoders/{name} imports {module}"
            if top == "ablate":
                allowed = module in ("ablate.stl", "ablate.registry") or module.startswith("ablate.stl.")
                assert allowed, f"encoders/{name} imports {module}"


def test_the_collate_helpers_live_in_encoders() -> None:
    from ablate.data import module
    from encoders.collate import collate_graphs, collate_sequences

    assert module.collate_graphs is collate_graphs and module.collate_sequences is collate_sequences
    with pytest.raises(ImportError):
        import ablate.data.collate  # noqa: F401


def test_every_registered_encoder_is_a_config_name() -> None:
    """``backbone.score_encoder`` allows the encoder config names: those are the registry's."""
    from ablate.config_rules import ENCODER_NAMES

    assert list(ENCODER_NAMES) == NAMES


# The sequence encoders' shared featurisation (encoders/sequence.py, #21): unchanged tokens.
F_ON_SPHERE = Eventually(0, 7, S)
SEQUENCE_FORMULAS = [*THREE, LONG, F_ON_SPHERE, TrueF()]


@pytest.mark.parametrize("name", ORDERED)
def test_sequence_encoders_featurize_to_the_stl_token_sequence(name: str) -> None:
    """GRU and Transformer read a formula as ``ablate.stl.encode.sequence``'s tokens, and
    batch them zero-padded to the longest with their lengths."""
    from ablate.stl.encode import TOKEN_DIM, sequence
    from encoders.sequence import SequenceEncoder

    cls = ENCODERS[name]
    assert issubclass(cls, SequenceEncoder) and cls.featurize is SequenceEncoder.featurize
    items = [cls.featurize(f) for f in SEQUENCE_FORMULAS]
    for f, item in zip(SEQUENCE_FORMULAS, items):
        expected = sequence(f)
        assert item.dtype == torch.float32 and item.shape == (len(expected), TOKEN_DIM)
        assert torch.equal(item, expected)
    tokens, lengths = cls.collate(items)
    longest = max(len(x) for x in items)
    assert tokens.shape == (len(items), longest, TOKEN_DIM) and tokens.dtype == torch.float32
    assert lengths.tolist() == [len(x) for x in items] and lengths.dtype == torch.int64
    for row, item in zip(tokens, items):
        assert torch.equal(row[: len(item)], item)
        assert not row[len(item):].any()  # zero padding


def test_sequence_tokens_are_the_documented_layout() -> None:
    """Hand-written tokens of two formulas (the values before the featurisation was shared):
    one-hot over ``! & | F G U ( )``, then (t_start, t_end), then (x, y, z, r); -1 off."""
    from encoders.gru import GRUEncoder
    from encoders.transformer import TransformerEncoder

    off = [-1.0] * 6
    f_token = [0, 0, 0, 1, 0, 0, 0, 0, 0, 7, -1, -1, -1, -1]
    sphere = [0] * 8 + [-1, -1, 0.5, -0.5, 1.5, 0.25]
    until = [[1, 0, 0, 0, 0, 0, 0, 0, *off], [0] * 8 + [-1, -1, -1, 0, -1, 1],  # !box(-1, 0, 1)
             [0, 0, 0, 0, 0, 1, 0, 0, 0, 5, -1, -1, -1, -1], [0] * 8 + [-1, -1, 1, 2, -1, 0.5]]
    expected = [torch.tensor(t, dtype=torch.float32) for t in ([f_token, sphere], until, [[0] * 8 + off])]
    for cls in (GRUEncoder, TransformerEncoder):
        items = [cls.featurize(f) for f in (F_ON_SPHERE, THREE[0], TrueF())]
        assert all(torch.equal(a, b) for a, b in zip(items, expected))
        tokens, lengths = cls.collate(items)
        assert lengths.tolist() == [2, 4, 1] and tokens.shape == (3, 4, 14)
        assert torch.equal(tokens[0, :2], expected[0]) and not tokens[0, 2:].any()


# ----------------------------------------------------------------------------- #26: gat, gin, graph_transformer, lm

GRAPH = ["gat", "gcn", "gin", "graph_transformer"]  # one GraphEncoder each: same features, readout
NEW_GRAPH = ["gat", "gin", "graph_transformer"]


def test_the_graph_encoders_share_gcns_features_depth_width_and_readout() -> None:
    from torch_geometric.nn import GATv2Conv, GCNConv, GINConv, TransformerConv

    from encoders.gcn import GraphEncoder

    layer = {"gcn": GCNConv, "gat": GATv2Conv, "gin": GINConv, "graph_transformer": TransformerConv}
    for name in GRAPH:
        cls = ENCODERS[name]
        assert issubclass(cls, GraphEncoder) and cls.featurize is GraphEncoder.featurize
        assert cls.collate is GraphEncoder.collate and cls.forward is GraphEncoder.forward
        enc = make(name)
        assert len(enc.convs) == 4 and all(type(c) is layer[name] for c in enc.convs)
        assert (enc.readout.in_features, enc.readout.out_features) == (256, 256)
        h = enc.convs[0](torch.randn(3, 8), torch.tensor([[0, 1], [2, 2]]))
        assert h.shape == (3, 256)  # 8 node features in, 256 out, in every layer after
    assert [(c.heads, c.out_channels) for c in make("gat").convs] == [(4, 64)] * 4
    assert [(c.heads, c.out_channels) for c in make("graph_transformer").convs] == [(4, 64)] * 4
    assert all(c.nn[0].out_features == 256 and c.eps.item() == 0 for c in make("gin").convs)
    for name in ("gat", "graph_transformer"):
        with pytest.raises(ValueError, match="multiple of heads"):
            make(name, hidden=30, heads=4)


def test_gcn_keeps_its_state_dict_keys() -> None:
    keys = [f"convs.{k}.{p}" for k in range(4) for p in ("bias", "lin.weight")] + ["readout.weight", "readout.bias"]
    assert list(make("gcn").state_dict()) == keys


def relabelled(data, rnd: random.Random):
    """The same graph with its nodes renumbered by a random permutation."""
    from torch_geometric.data import Data

    n = data.num_nodes
    new = torch.tensor(rnd.sample(range(n), n))  # node i becomes node new[i]
    x = torch.empty_like(data.x)
    x[new] = data.x
    return Data(x=x, edge_index=new[data.edge_index], num_nodes=n)


@pytest.mark.parametrize("name", GRAPH)
def test_graph_encoders_ignore_the_node_numbering(name: str) -> None:
    enc, rnd = small(name), random.Random(0)
    for f in [*THREE, LONG, MIXED]:
        data = enc.featurize(f)
        batch = enc.collate([data, *(relabelled(data, rnd) for _ in range(3))])
        with torch.no_grad():
            out = enc(batch)
        torch.testing.assert_close(out[1:], out[:1].expand(3, -1), atol=1e-5, rtol=0)


@pytest.mark.parametrize("name", NEW_GRAPH)
def test_new_graph_encoders_tell_until_sides_apart(name: str) -> None:
    """Until is not commutative: its left operand carries the is-left feature."""
    out = embed(small(name), [Until(0, 5, A, B), Until(0, 5, B, A)])
    assert (out[0] - out[1]).abs().max() > 1e-4


def test_lm_is_order_sensitive() -> None:
    out = embed(small("lm"), [MIXED, MIXED_PERMUTED])
    assert (out[0] - out[1]).abs().max() > 1e-4


@pytest.mark.parametrize("name", NEW_GRAPH)
def test_the_ood_duplication_changes_the_graph_encoders_input_and_output(name: str) -> None:
    import numpy as np

    from ablate.stl.augment import augment

    enc = small(name)
    for f in (MIXED, THREE[2]):
        g = augment(f, 2, np.random.default_rng(0))
        assert g != f and enc.featurize(g).num_nodes > enc.featurize(f).num_nodes
        out = embed(enc, [f, g])
        assert (out[0] - out[1]).abs().max() > 1e-4
