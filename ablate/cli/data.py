"""``ablate data key=value ...`` generates a dataset; ``ablate data show path=...`` draws one."""

from __future__ import annotations

import argparse

from ablate.config import apply_overrides


def register(subs) -> None:
    p = subs.add_parser(
        "data",
        help="generate demonstrations (ablate data env=linear n_specs=2000 workers=2 [device=auto|cpu|cuda]; "
        "on a GPU: device=cuda shard_size=512 workers=1), "
        "or draw them (ablate data show [path=DIR] [n=16]; default: the default dataset)",
    )
    p.add_argument("overrides", nargs="*", help="key=value settings, or 'show' then key=value")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.overrides[:1] == ["show"]:
        from ablate.data.show import ShowConfig, show

        config = apply_overrides(ShowConfig(), args.overrides[1:])
        print(f"wrote {show(config)}")
        return 0
    from ablate.data.generate import data_config
    from ablate.data.generate import run as generate

    root = generate(data_config(args.overrides))
    print(f"dataset: {root}")
    return 0
