# #43 item 3, its first step: does gcn + flow fit the protocol=paper Linear data (2,000
# specifications: template quotas 1:3:2:4, the reference's windows) when trained longer? The
# scale=cpu planner (U-Net width 16) for 150 epochs, snapshots every 50; the fit's own
# evaluation (operands shuffled, 256 train and 256 val specifications, 256 samples, 10 steps)
# scores the last weights; the sweep's scores the snapshots on train and the last weights in
# canonical order. Add encoders (gru, treelstm_hop) and seeds once a regime fits.
# `ablate sweep sweeps/study_regime.yaml`, resumable; docs/study.md says what it measured.
name: study-regime
fixed: [env=linear, backbone=flow, protocol=paper, logger.wandb=disabled, eval.n_specs=256,
        trainer.max_epochs=150, trainer.snapshot_every_n_epochs=50]
grid:
  encoder: [gcn]
eval:
  grid:
    scored:
      epoch50: [split=train, checkpoint=epoch-0050]
      epoch100: [split=train, checkpoint=epoch-0100]
      canonical: [split=val, shuffle_operands=false]
