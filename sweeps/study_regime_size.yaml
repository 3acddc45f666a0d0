# #43 item 3, second step: the 2,000-specification regime (study_regime.yaml) underfits
# (train 0.39). Does gcn + flow fit fewer protocol=paper specifications with a wider U-Net
# (width 32)? 320 and 640 specifications (256 and 512 train), about 3,000 training steps each
# (batch 256, 2 demonstrations a specification), snapshots every 250 epochs. The fit's evaluation:
# operands shuffled, 256 train and 64/128 val specifications (all there are), 256 samples,
# 10 steps; the sweep's: the epoch-500 snapshot on train (1,000 and 2,000 steps), and canonical order on val.
# `ablate sweep sweeps/study_regime_size.yaml`, resumable; docs/study.md says what it measured.
name: study-regime-size
fixed: [env=linear, backbone=flow, protocol=paper, encoder=gcn, logger.wandb=disabled,
        model.dim=32, eval.n_specs=256, trainer.val_every_n_epochs=10]
grid:
  size:
    n320: [data.n_specs=320, trainer.max_epochs=1500, trainer.snapshot_every_n_epochs=250]
    n640: [data.n_specs=640, trainer.max_epochs=750, trainer.snapshot_every_n_epochs=250]
eval:
  grid:
    scored:
      epoch500: [split=train, checkpoint=epoch-0500]
      canonical: [split=val, shuffle_operands=false]
