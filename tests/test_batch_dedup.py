"""A training batch encodes each distinct formula once (issue #43, item 1): the same loss and
gradients as encoding every item, and each item reads its own formula's row."""

from __future__ import annotations

import pytest
import torch
from planners import SMALL

from ablate.config import compose
from ablate.data.module import STLDataModule
from ablate.data.shards import load_dataset
from ablate.fit import build_planner


def planner_and_items(tiny_data, encoder: str, n: int = 12):
    cfg = compose([f"encoder={encoder}", *SMALL])
    manifest, _, _ = load_dataset(tiny_data)
    torch.manual_seed(0)
    planner, _ = build_planner(cfg, manifest["stats"])
    kind = type(planner.encoder)
    modules = [STLDataModule(tiny_data, featurize=kind.featurize, collate=kind.collate, dedup=d) for d in (True, False)]
    for m in modules:
        m.setup()
    data = modules[0].datasets["train"]
    order = torch.randperm(len(data), generator=torch.Generator().manual_seed(1))[:n].tolist()
    return planner, modules, [data[i] for i in order]


def loss_and_grads(planner, batch) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    planner.zero_grad()
    torch.manual_seed(2)  # the flow loss's draws
    loss = planner.backbone.loss(planner.rows(batch), planner.batch_condition(batch))
    loss.backward()
    return loss.detach(), {n: p.grad.clone() for n, p in planner.named_parameters() if p.grad is not None}


@pytest.mark.parametrize("encoder", ["gcn", "gru", "transformer", "treelstm", "treelstm_hop"])
def test_deduplicated_batches_give_the_same_loss_and_gradients(tiny_data, encoder: str) -> None:
    planner, (dedup, every), items = planner_and_items(tiny_data, encoder)
    specs = [it["spec"] for it in items]
    assert len(set(specs)) < len(specs)  # some specification appears twice
    once, all_items = dedup.collate(items), every.collate(items)
    assert all_items["cond_index"].tolist() == list(range(len(items)))
    distinct = list(dict.fromkeys(specs))
    assert once["cond_index"].tolist() == [distinct.index(s) for s in specs]
    loss_once, grads_once = loss_and_grads(planner, once)
    loss_all, grads_all = loss_and_grads(planner, all_items)
    torch.testing.assert_close(loss_once, loss_all, rtol=1e-6, atol=1e-7)
    assert grads_once.keys() == grads_all.keys() and any(n.startswith("encoder.") for n in grads_once)
    for name in grads_all:
        torch.testing.assert_close(grads_once[name], grads_all[name], rtol=1e-5, atol=1e-7, msg=name)


def test_each_item_reads_its_own_formula(tiny_data) -> None:
    """Row cond_index[b] of the batch's embedding is item b's formula's embedding."""
    planner, (dedup, _), items = planner_and_items(tiny_data, "gcn")
    batch = dedup.collate(items)
    encoder = planner.encoder.eval()
    with torch.no_grad():
        rows = encoder(batch["cond"])[batch["cond_index"]]
        alone = torch.cat([encoder(encoder.collate([it["cond"]])) for it in items])
    torch.testing.assert_close(rows, alone, rtol=1e-5, atol=1e-6)
    assert batch["cond"].num_graphs == len(set(it["spec"] for it in items))


def test_augmented_copies_of_one_formula_stay_apart(tiny_data) -> None:
    """With OOD augmentation each item reads the original or a copy: two items of one
    specification share a row only when they read the same features."""
    torch.manual_seed(0)
    module = STLDataModule(tiny_data, augment_k=3, augment_variants=3, augment_seed=1)
    module.setup()
    data = module.datasets["train"]
    spec = int(data.spec[0])
    items = [data[0] for _ in range(20)]
    batch = module.collate(items)
    picks = [it["cond_key"][1] for it in items]
    assert {it["cond_key"][0] for it in items} == {spec} and len(set(picks)) > 1
    assert batch["cond"].num_graphs == len(set(picks))
    for it, row in zip(items, batch["cond_index"].tolist()):
        assert torch.equal(batch["cond"].get_example(row).x, it["cond"].x)


def test_spec_batches_put_a_specifications_demonstrations_side_by_side(tiny_data) -> None:
    from ablate.data.module import SpecGroupedSampler

    spec = __import__("numpy").array([3, 1, 3, 2, 1, 2, 4, 4])
    sampler = SpecGroupedSampler(spec)
    torch.manual_seed(0)
    orders = [list(sampler) for _ in range(6)]
    for order in orders:
        assert sorted(order) == list(range(8)) and len(sampler) == 8  # every item once an epoch
        seen = [int(spec[i]) for i in order]
        assert all(seen[k] == seen[k + 1] for k in range(0, 8, 2))  # pairs side by side
        assert order == sorted(order, key=lambda i: (seen.index(spec[i]), i))  # stored order within
    assert len({tuple(o) for o in orders}) > 1  # a fresh order each epoch
    module = STLDataModule(tiny_data, batch_size=4, spec_batches=True)
    torch.manual_seed(0)
    batches = list(module.train_dataloader())
    assert sum(len(b["spec"]) for b in batches) == len(module.datasets["train"])
    assert all(b["cond"].num_graphs <= len(b["spec"]) // 2 + 1 for b in batches)
    assert sum(b["cond"].num_graphs == len(b["spec"]) // 2 for b in batches) >= len(batches) // 2
