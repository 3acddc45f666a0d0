# #44: the planner that executed 0.711 on PointMaze (sweeps/maze_states_only_10000.yaml: states-only
# knot U-Net, 64 knots, width 8, gcn 64 wide, feasible plan) on AntMaze, where the ant's waypoint
# policy tracks the planned xy. 1,536 specifications (1,520 solved, 2,777 demonstrations: 23 minutes
# of two free cores; 10,000 would take about 3 h on this CPU), 300 epochs (10,500 steps at batch
# 64, as many as the 4,000-specification PointMaze run's), snapshots every 100 epochs. Scored on the first
# 128 val specifications with 256 samples at epochs 100, 200 and 300, and at the study's protocol
# (256 val specifications, 1,024 samples) at the end, always with the most robust feasible plan.
# Three seeds (training and sampling), each about 17 minutes of training and 15 of evaluation here.
# `ablate sweep sweeps/antmaze_states_only.yaml`, resumable; docs/study.md says what it measured.
name: antmaze-states-only
fixed: [env=antmaze, data.n_specs=1536, data.workers=2, scale=study, encoder.hidden=64, encoder.out_dim=64,
        trainer.batch_size=64, trainer.max_epochs=300, trainer.snapshot_every_n_epochs=100,
        model.knots=64, model.net=unet, model.dim=8, optim.lr=2e-3, model.states_only=true,
        eval.n_specs=128, eval.samples=256, "eval.splits=[val]", eval.rank=feasible, logger.wandb=disabled]
grid:
  encoder: [gcn]
seeds: [0, 1, 2]
eval:
  grid:
    scored:
      epoch100: [checkpoint=epoch-0100]
      epoch200: [checkpoint=epoch-0200]
      final: []
      study: [n_specs=256, samples=1024]
