# #44: on 4,000 PointMaze specifications the states-only knot U-Net's val loss was still falling
# after 10,000 steps, and its feasible plan executed 0.477 [0.39, 0.56]. The same planner on
# 10,000 specifications for 100 epochs (about 25,000 steps), snapshots every 20 epochs (epoch 40
# is the 4,000-specification run's 10,000 steps). Scored as there (the first 128 val
# specifications, 256 samples, most robust and feasible plan) and at the study's protocol
# (256 val specifications, 1,024 samples, feasible plan).
# `ablate sweep sweeps/maze_states_only_10000.yaml`, resumable; docs/study.md says what it measured.
name: maze-states-only-10000
fixed: [env=pointmaze, data.n_specs=10000, data.workers=1, scale=study, encoder.hidden=64, encoder.out_dim=64,
        trainer.batch_size=64, trainer.max_epochs=100, trainer.snapshot_every_n_epochs=20,
        model.knots=64, model.net=unet, model.dim=8, optim.lr=2e-3, model.states_only=true,
        eval.n_specs=128, eval.samples=256, "eval.splits=[val]", logger.wandb=disabled]
grid:
  encoder: [gcn]
eval:
  grid:
    scored:
      epoch40: [checkpoint=epoch-0040]
      epoch40_feasible: [checkpoint=epoch-0040, rank=feasible]
      feasible: [rank=feasible]
      study_feasible: [n_specs=256, samples=1024, rank=feasible]
