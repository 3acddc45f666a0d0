"""A LightningDataModule over a generated dataset: demonstrations in memory, formulas
featurised once, trajectories normalised with the statistics stored in the dataset."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import lightning as L
import numpy as np
import torch
from torch import Tensor
from torch.utils.data import DataLoader, Dataset, Sampler

from ablate.data.shards import load_dataset
from ablate.stl import Formula, parse
from ablate.stl.augment import augment
from ablate.stl.encode import graph
from encoders.collate import collate_graphs, collate_sequences  # noqa: F401 (re-exported)

Featurize = Callable[[Formula], Any]
Collate = Callable[[list], Any]

# (dataset folder, its manifest, featuriser) -> {spec index: features}: each formula is
# featurised once per process, and a dataset regenerated in place gets fresh features
_FEATURE_CACHE: dict[tuple[str, str, str], dict[int, Any]] = {}


class Normalizer:
    """Per-dimension standardisation with the dataset's training statistics."""

    def __init__(self, stats: dict) -> None:
        self.mean = {k: torch.tensor(v["mean"], dtype=torch.float32) for k, v in stats.items()}
        self.std = {k: torch.tensor(v["std"], dtype=torch.float32) for k, v in stats.items()}

    def encode(self, key: str, x: Tensor) -> Tensor:
        return (x - self.mean[key].to(x)) / self.std[key].to(x)

    def decode(self, key: str, x: Tensor) -> Tensor:
        return x * self.std[key].to(x) + self.mean[key].to(x)


class DemoDataset(Dataset):
    """Demonstrations of one split. Item: dict with ``states`` (T+1, n) and ``controls``
    (T, m), normalised; ``x0`` (n,) normalised like the states; ``cond`` the formula's
    features; ``cond_key`` (spec index, variant: 0 the original) which features those are;
    ``spec`` the specification index; ``formula`` its STL text.

    ``variants`` (spec index -> features of OOD-augmented copies of its formula, the same
    meaning): each item then draws its ``cond`` uniformly from the original and those copies,
    anew every time it is read; ``formula`` stays the original text."""

    def __init__(self, demos: dict[str, np.ndarray], features: dict[int, Any], norm: Normalizer,
                 formulas: dict[int, str], variants: dict[int, list] | None = None):
        self.states = norm.encode("states", torch.from_numpy(demos["states"]))
        self.controls = norm.encode("controls", torch.from_numpy(demos["controls"]))
        self.spec = demos["spec_index"]
        self.features, self.formulas, self.variants = features, formulas, variants or {}

    def cond(self, spec: int) -> tuple[Any, int]:
        """The features an item of ``spec`` reads and which they are (0: the original)."""
        extra = self.variants.get(spec, ())
        pick = int(torch.randint(len(extra) + 1, ())) if extra else 0
        return (extra[pick - 1] if pick else self.features[spec]), pick

    def __len__(self) -> int:
        return len(self.spec)

    def __getitem__(self, i: int) -> dict:
        spec = int(self.spec[i])
        cond, pick = self.cond(spec)
        return {"states": self.states[i], "controls": self.controls[i], "x0": self.states[i, 0],
                "cond": cond, "cond_key": (spec, pick), "spec": spec, "formula": self.formulas[spec]}


class SpecGroupedSampler(Sampler[int]):
    """Training order with each specification's demonstrations side by side: the
    specifications in a fresh random order every epoch (torch's global generator), the items of
    each in stored order. Cut into batches, a batch then holds every demonstration of most of
    its specifications (2 per specification: B / 2 distinct formulas), which the batch
    encodes once each."""

    def __init__(self, spec: np.ndarray) -> None:
        self.groups = [np.flatnonzero(spec == s) for s in np.unique(spec)]

    def __len__(self) -> int:
        return sum(len(g) for g in self.groups)

    def __iter__(self):
        for k in torch.randperm(len(self.groups)).tolist():
            yield from self.groups[k].tolist()


class STLDataModule(L.LightningDataModule):
    """Train/val loaders over a dataset folder. ``featurize`` turns a formula into encoder
    input (default: PyG graph) and ``collate`` batches those (default: PyG ``Batch``).

    OOD augmentation in training (``augment_k`` > 0): every training formula also gets
    ``augment_variants`` copies whose ``&``/``|`` nodes carry 1..k duplicated operands, k drawn
    from 1..``augment_k`` per copy (:func:`ablate.stl.augment.augment`; robustness unchanged),
    made once from ``augment_seed``; a training item reads the original or one copy at random.
    Validation formulas are never augmented.

    A batch encodes each distinct formula once (``dedup=True``): its ``cond`` holds the
    distinct features in order of first appearance (U of them) and ``cond_index`` (B,) the
    row of ``cond`` each item reads (the demonstrations of one specification share a row);
    ``dedup=False``: one ``cond`` row per item, ``cond_index`` = 0..B-1. Training batches are
    drawn item by item at random (a batch of 256 from thousands of specifications holds few
    pairs), or, with ``spec_batches=True``, by :class:`SpecGroupedSampler` (the demonstrations
    of a specification in one batch: half as many formulas to encode)."""

    def __init__(self, root: str | Path, batch_size: int = 256, featurize: Featurize = graph,
                 collate: Collate = collate_graphs, num_workers: int = 0, augment_k: int = 0,
                 augment_variants: int = 4, augment_seed: int = 0, dedup: bool = True,
                 spec_batches: bool = False) -> None:
        super().__init__()
        self.root, self.batch_size, self.num_workers = Path(root), batch_size, num_workers
        self.dedup, self.spec_batches = dedup, spec_batches
        self.featurize, self.collate_cond = featurize, collate
        self.augment_k, self.augment_variants, self.augment_seed = augment_k, augment_variants, augment_seed
        self.datasets: dict[str, DemoDataset] = {}

    def setup(self, stage: str | None = None) -> None:
        if self.datasets:
            return
        manifest, specs, demos = load_dataset(self.root)
        self.manifest, self.normalizer = manifest, Normalizer(manifest["stats"])
        key = (str(self.root.resolve()), json.dumps(manifest["settings"], sort_keys=True),
               getattr(self.featurize, "__qualname__", repr(self.featurize)))
        cache = _FEATURE_CACHE.setdefault(key, {})
        for index, text in zip(specs["spec_index"].tolist(), specs["formula"]):
            if index not in cache:
                cache[index] = self.featurize(parse(text))
        formulas = {i: str(t) for i, t in zip(specs["spec_index"].tolist(), specs["formula"])}
        split_of = dict(zip(specs["spec_index"].tolist(), specs["split"].tolist()))
        in_val = np.array([split_of[i] == 1 for i in demos["spec_index"].tolist()], dtype=bool)
        variants = self._variants(formulas, split_of) if self.augment_k else None
        for name, mask in (("train", ~in_val), ("val", in_val)):
            part = {k: v[mask] for k, v in demos.items()}
            self.datasets[name] = DemoDataset(part, cache, self.normalizer, formulas,
                                              variants if name == "train" else None)

    def _variants(self, formulas: dict[int, str], split_of: dict[int, int]) -> dict[int, list]:
        """Features of ``augment_variants`` augmented copies of each training formula."""
        rng = np.random.default_rng(self.augment_seed)
        out = {}
        for index in sorted(i for i, s in split_of.items() if s == 0):
            formula = parse(formulas[index])
            ks = rng.integers(1, self.augment_k + 1, size=self.augment_variants)
            out[index] = [self.featurize(augment(formula, int(k), rng)) for k in ks]
        return out

    def collate(self, items: list[dict]) -> dict:
        out = {k: torch.stack([it[k] for it in items]) for k in ("states", "controls", "x0")}
        rows: dict[Any, int] = {}  # cond_key (or the item's position) -> its row in out["cond"]
        firsts, index = [], []  # the first item of each row; each item's row
        for k, it in enumerate(items):
            key = it["cond_key"] if self.dedup else k
            if key not in rows:
                rows[key] = len(firsts)
                firsts.append(it["cond"])
            index.append(rows[key])
        out["cond"] = self.collate_cond(firsts)
        out["cond_index"] = torch.tensor(index)
        out["spec"] = torch.tensor([it["spec"] for it in items])
        out["formula"] = [it["formula"] for it in items]  # STL text, for losses that need it
        return out

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        self.setup()
        data = self.datasets[split]
        sampler = SpecGroupedSampler(data.spec) if shuffle and self.spec_batches else None
        return DataLoader(data, batch_size=self.batch_size, shuffle=shuffle and sampler is None, sampler=sampler,
                          collate_fn=self.collate, num_workers=self.num_workers)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)
