"""OOD augmentation in training (``data.augment_k``): training items read their formula or an
augmented copy of it (same meaning, more nodes); validation items never do."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ablate.cli import main
from ablate.data.module import STLDataModule
from ablate.stl import parse
from ablate.stl.encode import graph
from test_run_safety import fit_args


def node_counts(module: STLDataModule, split: str, spec: int, reads: int = 60) -> set[int]:
    data = module.datasets[split]
    i = int(np.flatnonzero(data.spec == spec)[0])
    return {int(data[i]["cond"].num_nodes) for _ in range(reads)}


def test_training_items_read_the_original_or_an_augmented_copy(tiny_data):
    torch.manual_seed(0)
    plain = STLDataModule(tiny_data, batch_size=4)
    plain.setup()
    module = STLDataModule(tiny_data, batch_size=4, augment_k=3, augment_variants=3, augment_seed=1)
    module.setup()
    train = module.datasets["train"]
    spec = int(train.spec[0])
    original = int(graph(parse(train.formulas[spec])).num_nodes)
    assert node_counts(plain, "train", spec) == {original}
    seen = node_counts(module, "train", spec)
    assert original in seen and len(seen) > 1 and max(seen) > original
    assert len(train.variants[spec]) == 3
    val = module.datasets["val"]
    for spec in set(val.spec.tolist()):
        assert node_counts(module, "val", spec, reads=5) == {int(graph(parse(val.formulas[spec])).num_nodes)}


def test_the_copies_are_made_from_the_seed(tiny_data):
    a = STLDataModule(tiny_data, augment_k=2, augment_seed=5)
    b = STLDataModule(tiny_data, augment_k=2, augment_seed=5)
    a.setup(), b.setup()
    spec = next(iter(a.datasets["train"].variants))
    counts = [[int(g.num_nodes) for g in m.datasets["train"].variants[spec]] for m in (a, b)]
    assert counts[0] == counts[1]


def test_fit_with_augmentation_trains(tiny_data, tmp_path):
    assert main(fit_args(tiny_data, tmp_path / "aug", "data.augment_k=2", "encoder=gru")) == 0
    assert (tmp_path / "aug" / "results.json").exists()


@pytest.mark.parametrize("override, message", [("data.augment_k=-1", "data.augment_k=-1: must be >= 0"),
                                               ("data.augment_variants=0", "data.augment_variants=0")])
def test_bad_augmentation_settings_are_one_line(tiny_data, tmp_path, capsys, override, message):
    assert main(fit_args(tiny_data, tmp_path / "r", override)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
