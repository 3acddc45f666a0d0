# #44: maze_states_only.yaml's knot U-Net overfits its 800 training specifications after about
# 200 epochs (val loss 0.30 at epoch 190, 0.47 at 340). The same 10,000 steps on four times the
# data: 4,000 PointMaze specifications, 100 epochs, snapshots every 25; scored as there (128 val
# specifications, 256 samples), executing the most robust and the feasible plan.
# `ablate sweep sweeps/maze_states_only_4000.yaml`, resumable; docs/study.md says what it measured.
name: maze-states-only-4000
fixed: [env=pointmaze, data.n_specs=4000, data.workers=1, scale=study, encoder.hidden=64, encoder.out_dim=64,
        trainer.batch_size=64, trainer.max_epochs=100, trainer.snapshot_every_n_epochs=25,
        model.knots=64, model.net=unet, model.dim=8, optim.lr=2e-3, model.states_only=true,
        eval.n_specs=128, eval.samples=256, "eval.splits=[val]", logger.wandb=disabled]
grid:
  encoder: [gcn]
eval:
  grid:
    scored:
      epoch50: [checkpoint=epoch-0050]
      epoch50_feasible: [checkpoint=epoch-0050, rank=feasible]
      feasible: [rank=feasible]
