# #44: the states-only knot U-Net on PointMaze, trained ten times longer than its first
# measurement (400 epochs, 10,000 steps at batch 64 on the 1,000-specification dataset), with
# snapshots every 100 epochs; each snapshot scored on the first 128 val specifications at 256
# samples, executing the most robust plan (the paper's choice) and the feasible one
# (eval.rank=feasible: satisfying by its own states, fewest planned positions in walls).
# Does the share of planned positions in walls fall with training, and the executed rate rise?
# `ablate sweep sweeps/maze_states_only.yaml`, resumable; docs/study.md says what it measured.
name: maze-states-only
fixed: [env=pointmaze, data.n_specs=1000, scale=study, encoder.hidden=64, encoder.out_dim=64,
        trainer.batch_size=64, trainer.max_epochs=400, trainer.snapshot_every_n_epochs=100,
        model.knots=64, model.net=unet, model.dim=8, optim.lr=2e-3, model.states_only=true,
        eval.n_specs=128, eval.samples=256, "eval.splits=[val]", logger.wandb=disabled]
grid:
  encoder: [gcn]
eval:
  grid:
    checkpoint: [epoch-0100, epoch-0200, epoch-0300, epoch-0400]
    rank: [robustness, feasible]
