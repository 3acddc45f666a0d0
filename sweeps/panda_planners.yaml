# #44 item 4, Panda: does a U-Net or knots lift the executed rate the MLP planner leaves at
# 0.40-0.45 (out of capacity: train and val loss together)? The same 1,000-specification Panda
# data, gcn + flow, 100 epochs at batch 64 for each planner; 128 val specifications, 256
# samples, 10 steps. `ablate sweep sweeps/panda_planners.yaml`; docs/study.md says what it measured.
name: panda-planners
fixed: [env=panda, data.n_specs=1000, data.workers=1, scale=study, trainer.max_epochs=100,
        trainer.batch_size=64, eval.n_specs=128, eval.samples=256, "eval.splits=[val]",
        logger.wandb=disabled]
grid:
  planner:
    mlp: [model.net=mlp]
    mlp_knots16: [model.net=mlp, model.knots=16]
    unet16: [model.net=unet, model.dim=16]
