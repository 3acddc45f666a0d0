"""The reference code's model designs (issue #41): the GCN's depth, last activation and
readout; ``treelstm_hop`` against a per-node reference; the encoder sizes of ``protocol=paper``;
the U-Net's linear attention; per-channel loss weights."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf

import backbones
import encoders
from ablate.config import ConfigError, compose, group_kwargs
from ablate.config_rules import ConfigValueError
from ablate.stl import Always, And, Box, Circle, Eventually, Formula, Not, Or, TrueF, Until
from ablate.stl.encode import graph, node_features, tree
from backbones.attention import LinearAttention, ResidualAttention
from backbones.unet import TemporalUNet

A, B, C = Circle(1, 2, 0.5), Box(-1, 0, 1), Circle(2, -2, 0.75)
FORMULAS = [
    Until(0, 5, Not(B), A),
    Eventually(0, 10, Always(0, 3, And((A, Not(B))))),
    Or((A, B, Eventually(2, 4, C))),
    And((Eventually(0, 9, A), Always(0, 9, Not(B)), Or((C, Until(1, 4, A, Not(C)))))),
    A,
    TrueF(),
]


def paper_encoder(name: str) -> encoders.Encoder:
    cfg = compose(["protocol=paper", f"encoder={name}"])
    return encoders.make(name, **group_kwargs(cfg.encoder))


def n_params(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


# ----------------------------------------------------------------------------- GCN


def test_the_reference_gcn_has_the_parameters_of_five_gcnconv_layers() -> None:
    """``[8] + [256]*4 + [256]``: five GCNConv layers, each a weight (in x out) and a bias (out),
    and nothing else (no Linear head)."""
    dims = [8] + [256] * 4 + [256]
    closed_form = sum(a * b + b for a, b in zip(dims[:-1], dims[1:]))
    assert closed_form == 8 * 256 + 256 + 4 * (256 * 256 + 256)
    gcn = paper_encoder("gcn")
    assert n_params(gcn) == closed_form
    assert [(c.in_channels, c.out_channels) for c in gcn.convs] == list(zip(dims[:-1], dims[1:]))
    assert sorted(gcn.state_dict()) == sorted(f"convs.{k}.{p}" for k in range(5) for p in ("bias", "lin.weight"))
    # this project's GCN (the default) keeps its 4 layers and its head
    assert n_params(encoders.make("gcn")) == 8 * 256 + 256 + 3 * (256 * 256 + 256) + 256 * 256 + 256


def dense_gcn(enc, formula: Formula, last_relu: bool) -> torch.Tensor:
    """GCN by dense matrices, in float64, from the module's weights: per layer
    D^-1/2 (A + I) D^-1/2 H W^T + b with A[i, j] = 1 for an edge j -> i (child -> parent) and D
    the row sums of A + I; ReLU between layers (and after the last where ``last_relu``); the
    mean over the nodes; no head -> (out_dim,)."""
    data = graph(formula)
    n = data.num_nodes
    adj = torch.eye(n, dtype=torch.float64)
    adj[data.edge_index[1], data.edge_index[0]] = 1.0
    d = adj.sum(1).rsqrt()
    norm = d[:, None] * adj * d[None, :]
    h = data.x.double()
    for k, conv in enumerate(enc.convs):
        h = norm @ h @ conv.lin.weight.double().T + conv.bias.double()
        if last_relu or k < len(enc.convs) - 1:
            h = h.relu()
    return h.mean(0)


@pytest.mark.parametrize("last", ["none", "relu"])
def test_the_mean_readout_gcn_matches_a_dense_computation(last: str) -> None:
    torch.manual_seed(0)
    enc = encoders.make("gcn", hidden=16, out_dim=8, layers=3, last_activation=last, readout="mean").eval()
    with torch.no_grad():
        out = enc.embed(FORMULAS)
    expected = torch.stack([dense_gcn(enc, f, last == "relu") for f in FORMULAS]).float()
    torch.testing.assert_close(out, expected, atol=1e-5, rtol=1e-5)
    assert out.shape == (len(FORMULAS), 8)
    assert (out < 0).any() == (last == "none")  # no ReLU after the last layer: negative means occur


def test_the_gcn_design_keys_are_checked() -> None:
    cfg = compose(["protocol=paper", "encoder=gcn"])
    assert (cfg.encoder.layers, cfg.encoder.last_activation, cfg.encoder.readout) == (5, "none", "mean")
    strict = compose(["encoder=gcn"])
    assert (strict.encoder.layers, strict.encoder.last_activation, strict.encoder.readout) == (4, "relu", "linear")
    with pytest.raises(ConfigValueError, match=r"^encoder\.readout=max: must be one of linear, mean$"):
        compose(["encoder.readout=max"])
    with pytest.raises(ConfigValueError, match=r"^encoder\.last_activation=tanh: must be one of relu, none$"):
        compose(["encoder.last_activation=tanh"])
    with pytest.raises(ValueError, match="gcn: readout='max'; choose one of linear, mean"):
        encoders.make("gcn", readout="max")


# ----------------------------------------------------------------------------- treelstm_hop

SLOT = {Not: 0, And: 1, Or: 2, Eventually: 3, Always: 4, Until: 5, Box: 6}  # the reference's one-hot


def hop_reference(enc, formula: Formula) -> torch.Tensor:
    """The stacked one-hop child-sum layers node by node, in float64, from the module's
    weights: every layer reads the previous layer's children's (h, c), gates by ReLU; the mean
    of the last h over the nodes, then the head -> (out_dim,)."""
    t = tree(formula)
    nodes: list[Formula] = []

    def collect(f: Formula) -> None:  # the same bottom-up numbering as tree()
        for c in f.children:
            collect(c)
        nodes.append(f)

    collect(formula)
    xs = []
    for i, node in enumerate(nodes):
        onehot = [0.0] * 7
        if type(node) in SLOT:
            onehot[SLOT[type(node)]] = 1.0
        xs.append(torch.tensor(onehot + t.x[i, 1:].tolist(), dtype=torch.float64))
    hid = enc.hidden
    h = [torch.zeros(hid, dtype=torch.float64) for _ in nodes]
    c = [torch.zeros(hid, dtype=torch.float64) for _ in nodes]
    for k in range(len(enc.cells)):
        W = {n: v.detach().double() for n, v in enc.cells[k].state_dict().items()}
        new_h, new_c = [], []
        for j, x in enumerate(xs):
            kids = t.children[j]
            h_tilde = sum((h[q] for q in kids), torch.zeros(hid, dtype=torch.float64))
            i_, o_, u_ = (W["iou_x.weight"] @ x + W["iou_x.bias"] + W["iou_h.weight"] @ h_tilde).chunk(3)
            cj = torch.relu(i_) * torch.tanh(u_)
            for q in kids:
                cj = cj + torch.relu(W["f_x.weight"] @ x + W["f_x.bias"] + W["f_h.weight"] @ h[q]) * c[q]
            new_h.append(torch.relu(o_) * torch.tanh(cj))
            new_c.append(cj)
        h, c = new_h, new_c
    head = {n: v.detach().double() for n, v in enc.readout.state_dict().items()}
    return head["weight"] @ torch.stack(h).mean(0) + head["bias"]


def test_treelstm_hop_matches_a_per_node_reference() -> None:
    torch.manual_seed(3)
    enc = encoders.make("treelstm_hop", hidden=12, out_dim=6, layers=4).eval()
    for p in enc.parameters():  # larger weights than the default init, so every term matters
        torch.nn.init.normal_(p, std=0.5)
    with torch.no_grad():
        out = enc.embed(FORMULAS)
    expected = torch.stack([hop_reference(enc, f) for f in FORMULAS]).float()
    torch.testing.assert_close(out, expected, atol=1e-5, rtol=1e-5)


def test_treelstm_hop_features_are_the_reference_one_hot_and_the_graph_features() -> None:
    f = Until(0, 5, Not(B), Or((A, Eventually(1, 3, C))))
    data = encoders.ENCODERS["treelstm_hop"].featurize(f)
    base = graph(f)
    assert data.x.shape == (base.num_nodes, 14) and torch.equal(data.edge_index, base.edge_index)
    t = tree(f)
    kinds = [type(n) for n in (B, Not(B), A, C, Eventually(1, 3, C), Or((A, C)), f)]  # bottom-up order
    for i, kind in enumerate(kinds):
        expected = [0.0] * 7
        if kind in SLOT:
            expected[SLOT[kind]] = 1.0
        assert data.x[i, :7].tolist() == expected, kind
        assert data.x[i, 7:].tolist() == t.x[i, 1:].tolist()
    assert data.x[2, :7].sum() == 0  # a round atom: no type slot, as in the reference


def test_treelstm_hop_reads_one_hop_per_layer() -> None:
    """A layer reads only the previous layer's children (the first reads zeros): after L layers
    a node's state depends on its descendants down to L - 1 levels below it, no deeper (the
    atom of F G F atom is 3 levels below the root: not seen by 3 layers, seen by 4)."""
    torch.manual_seed(0)
    enc = encoders.make("treelstm_hop", hidden=8, out_dim=4, layers=3).eval()
    deep = [Eventually(0, 5, Always(0, 3, Eventually(1, 2, atom))) for atom in (A, C)]
    roots = []
    with torch.no_grad():
        for f in deep:
            batch = enc.collate([enc.featurize(f)])
            h = c = batch.x.new_zeros(batch.num_nodes, 8)
            for cell in enc.cells:
                h, c = cell(batch.x, h, c, batch.edge_index)
            roots.append(h[-1])  # the root is numbered last
        assert torch.equal(roots[0], roots[1])
        assert (enc.embed(deep[:1]) - enc.embed(deep[1:])).abs().max() > 1e-6  # the mean sees the atom
    four = encoders.make("treelstm_hop", hidden=8, out_dim=4, layers=4).eval()
    with torch.no_grad():
        batches = [four.collate([four.featurize(f)]) for f in deep]
        ends = []
        for batch in batches:
            h = c = batch.x.new_zeros(batch.num_nodes, 8)
            for cell in four.cells:
                h, c = cell(batch.x, h, c, batch.edge_index)
            ends.append(h[-1])
    assert (ends[0] - ends[1]).abs().max() > 1e-6  # four layers reach it
    assert paper_encoder("treelstm_hop").hidden == 256 and len(paper_encoder("treelstm_hop").cells) == 4


# ----------------------------------------------------------------------------- sizes at protocol=paper


def test_the_sequence_encoders_have_the_reference_sizes_at_protocol_paper() -> None:
    gru = paper_encoder("gru")
    assert (gru.gru.hidden_size, gru.gru.num_layers, gru.out_dim) == (256, 4, 256)
    bert = paper_encoder("transformer").bert.config
    assert (bert.hidden_size, bert.num_attention_heads, bert.intermediate_size, bert.num_hidden_layers) == (
        256, 2, 256, 4)
    assert compose(["encoder=transformer"]).encoder.ffn == 512  # strict keeps this project's FFN


# ----------------------------------------------------------------------------- attention


def naive_linear_attention(att: LinearAttention, x: torch.Tensor) -> torch.Tensor:
    """The reference's formula by loops over heads and channels, float64: x (B, C, T)."""
    Wqkv = att.to_qkv.weight.double()[:, :, 0]
    Wo, bo = att.to_out.weight.double()[:, :, 0], att.to_out.bias.double()
    xb = x.double()
    out = []
    for b in range(x.shape[0]):
        q, k, v = (Wqkv @ xb[b]).chunk(3)  # (h*d, T) each
        heads = []
        for h in range(att.heads):
            s = slice(32 * h, 32 * (h + 1))
            kh = torch.softmax(k[s], dim=-1)  # over time
            context = torch.zeros(32, 32, dtype=torch.float64)
            for t in range(x.shape[2]):
                context += torch.outer(kh[:, t], v[s][:, t])
            heads.append(context.T @ (q[s] * 32 ** -0.5))
        out.append(Wo @ torch.cat(heads) + bo[:, None])
    return torch.stack(out)


def test_linear_attention_is_the_reference_formula() -> None:
    torch.manual_seed(0)
    att = LinearAttention(16)
    x = torch.randn(2, 16, 8)
    torch.testing.assert_close(att(x).double(), naive_linear_attention(att, x), atol=1e-5, rtol=1e-5)
    res = ResidualAttention(16)
    normed = torch.nn.functional.layer_norm(x.transpose(1, 2), (16,)).transpose(1, 2)
    torch.testing.assert_close(res(x), x + res.attention(normed))


def test_unet_attention_keeps_shapes_and_is_on_the_gradient_path() -> None:
    torch.manual_seed(0)
    plain = TemporalUNet(channels=3, cond_dim=6, dim=8)
    net = TemporalUNet(channels=3, cond_dim=6, dim=8, attention=True)
    attn = [m for m in net.modules() if isinstance(m, ResidualAttention)]
    assert len(attn) == 4 + 1 + 4  # every down level, the middle, every up level
    assert not any(isinstance(m, ResidualAttention) for m in plain.modules())
    x, t, cond = torch.randn(5, 16, 3), torch.rand(5), torch.randn(5, 6)
    out = net(x, t, cond)
    assert out.shape == x.shape == plain(x, t, cond).shape
    (out * torch.randn_like(out)).sum().backward()
    named = [(n, p) for n, p in net.named_parameters() if "attn" in n]
    assert named and len(named) == 9 * 5  # norm weight, bias; qkv; out weight, bias
    for n, p in named:
        assert p.grad is not None and p.grad.abs().sum() > 0, n
    # the attention changes the function: the same other weights give another output
    missing, unexpected = plain.load_state_dict(net.state_dict(), strict=False)
    assert not missing and unexpected
    assert (plain(x, t, cond) - out.detach()).abs().max() > 1e-4


def test_model_attention_reaches_the_backbone_and_needs_the_unet() -> None:
    from ablate.factory import build_planner

    stats = {"states": {"mean": [0.0, 0.0], "std": [1.0, 1.0]}, "controls": {"mean": [0.0, 0.0], "std": [1.0, 1.0]}}
    small = ["encoder.hidden=8", "encoder.out_dim=8", "model.dim=8", "model.x0_dim=8"]
    with_attention, _ = build_planner(compose([*small, "model.attention=true"]), stats)
    without, _ = build_planner(compose(small), stats)
    count = sum(isinstance(m, ResidualAttention) for m in with_attention.modules())
    assert count == 9 and not any(isinstance(m, ResidualAttention) for m in without.modules())
    with pytest.raises(ConfigValueError, match=r"^model\.attention=true: only the U-Net has attention \(model\.net=mlp\)"):
        compose(["model.net=mlp", "model.attention=true"])
    with pytest.raises(ValueError, match="model.attention=true: the mlp network has no attention"):
        backbones.make("flow", channels=2, horizon=16, cond_dim=4, dim=8, net="mlp", attention=True)


# ----------------------------------------------------------------------------- channel weights


def test_weighted_mse_is_the_hand_computation() -> None:
    flow = backbones.make("flow", channels=2, horizon=8, cond_dim=4, dim=8)
    pred = torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])
    target = torch.zeros_like(pred)
    assert flow.mse(pred, target).item() == pytest.approx((1 + 4 + 9 + 16) / 4)
    flow.set_channel_weights([1.0, 3.0])  # / mean 2: 0.5, 1.5
    assert flow.channel_weights.tolist() == [0.5, 1.5]
    # (1 * 0.5 + 4 * 1.5 + 9 * 0.5 + 16 * 1.5) / 4 = 35 / 4
    assert flow.mse(pred, target).item() == pytest.approx(8.75)
    flow.set_channel_weights([2.0, 6.0])  # only the ratio counts
    assert flow.mse(pred, target).item() == pytest.approx(8.75)
    assert "channel_weights" not in flow.state_dict()  # set by the config, not saved
    with pytest.raises(ValueError, match="channel weights must be finite, >= 0 and not all 0"):
        flow.set_channel_weights([0.0, 0.0])


@pytest.mark.parametrize("name", ["flow", "ddpm"])
def test_the_training_loss_weights_its_channels(name: str) -> None:
    """The weighted loss is the hand-weighted mean of the same squared errors (same draws)."""
    torch.manual_seed(0)
    bb = backbones.make(name, channels=3, horizon=8, cond_dim=4, dim=8)
    x1, cond = torch.randn(4, 8, 3), torch.randn(4, 4)
    errors = {}

    def capture(prediction, target):
        errors["sq"] = (prediction - target).square().detach()
        return type(bb).mse(bb, prediction, target)

    bb.mse = capture
    torch.manual_seed(1)
    uniform = bb.loss(x1, cond)
    sq = errors["sq"]
    assert uniform.item() == pytest.approx(sq.mean().item(), rel=1e-6)
    bb.set_channel_weights([1.0, 0.0, 3.0])
    torch.manual_seed(1)
    weighted = bb.loss(x1, cond)
    assert torch.equal(errors["sq"], sq)  # the same draws
    hand = (sq[..., 0].sum() * 0.75 + sq[..., 2].sum() * 2.25) / sq.numel()
    assert weighted.item() == pytest.approx(hand.item(), rel=1e-6)
    assert weighted.item() != pytest.approx(uniform.item(), rel=1e-3)


def test_protocol_paper_weights_antmazes_torques_by_a_twentieth() -> None:
    from ablate.factory import build_planner

    cfg = compose(["protocol=paper", "env=antmaze", "encoder.hidden=8", "encoder.out_dim=8", "model.dim=8"])
    assert OmegaConf.to_container(cfg.model.channel_weights) == [0.05] * 8 + [1.0] * 2
    assert compose(["env=antmaze"]).model.channel_weights is None
    assert compose(["protocol=paper"]).model.channel_weights is None  # Linear: uniform
    stats = {"states": {"mean": [0.0] * 2, "std": [1.0] * 2}, "controls": {"mean": [0.0] * 8, "std": [1.0] * 8}}
    planner, env = build_planner(cfg, stats)
    assert (env.control_dim, env.state_dim) == (8, 2)  # rows: 8 torques, then x, y
    mean = (8 * 0.05 + 2 * 1.0) / 10
    torch.testing.assert_close(planner.backbone.channel_weights,
                               torch.tensor([0.05 / mean] * 8 + [1.0 / mean] * 2))
    wrong = compose(["model.channel_weights=[1.0, 0.05]", "encoder.hidden=8", "encoder.out_dim=8", "model.dim=8"])
    with pytest.raises(ValueError, match=r"^model\.channel_weights: 2 weights for the 4 channels of env linear "
                                         r"\(rows: 2 controls, then 2 states\)$"):
        build_planner(wrong, {k: {"mean": [0.0] * 2, "std": [1.0] * 2} for k in ("states", "controls")})
    with pytest.raises(ConfigValueError, match=r"^model\.channel_weights=\[-1, 1\]: must be null or a non-empty"):
        compose(["model.channel_weights=[-1, 1]"])
    with pytest.raises(ConfigError):
        compose(["model.channel_weight=[1, 1]"])
