# Learned planners on every environment (#24), scale=study: GCN + flow on Dubins, PointMaze,
# AntMaze and Panda (Linear's are the encoder study's), each on its own generated dataset
# (sizes beside the env below: what the 2-core CPU generates in the budget; docs/study.md),
# the encoder 64 wide as in the encoder study. Each fit ends with 256 train and 256 val
# specifications at 1024 samples, 10 Euler steps (mazes: the best plan executed in the
# simulator). Beside them, where the paper has them: gcn + ddpm (TeLoGraD), CTG and LTLDoG,
# and the classical planners (not on the simulated mazes, as in the paper's Fig. 2); on the
# mazes a U-Net planner beside the MLP one.
# `ablate sweep sweeps/study_envs.yaml [--only 'pointmaze-*']`, resumable.
name: study-envs
fixed: [scale=study, encoder.hidden=64, encoder.out_dim=64, logger.wandb=disabled]
grid:
  env: [linear, dubins, pointmaze, antmaze, panda]
  data.n_specs: [10000, 10000, 10000, 4000, 4000]
  method:
    telograf: [encoder=gcn, backbone=flow]
    # the mazes' 512 steps: the MLP did not learn them (docs/study.md); the U-Net of width 8
    # did in a probe (tools/loss_probe.py), at about 5x the MLP's cost a step, so 40 epochs
    telograf_unet: [encoder=gcn, backbone=flow, model.net=unet, model.dim=8, optim.lr=2e-3, trainer.max_epochs=40]
    # Panda's 4,000 specifications give 18 steps an epoch: its val loss was still falling at 150
    # epochs (0.95 against Dubins' 0.49 at 8,850 steps), so 4x the epochs (docs/study.md)
    telograf_e600: [encoder=gcn, backbone=flow, trainer.max_epochs=600]
    # the paper's other learned rows, where it has them beside the classical planners
    telograd: [encoder=gcn, backbone=ddpm]
    ctg: [encoder=goal, backbone=ctg]
    ltldog: [encoder=goal, backbone=ltldog]
    grad: [method=grad]
    grad_lite: [method=grad_lite]
    cem: [method=cem]
# AntMaze: 4,000 specifications, about 80 minutes of two free cores (0.8 specs/s; resumable by
# shard); its first cell had 1,536, which overfit them (docs/study.md)
zip: [[env, data.n_specs]]
exclude:
  # Linear's learned planners are the encoder study's (sweeps/study_encoders.yaml): only the
  # classical planners here, on the same 10,000-specification dataset
  - {env: linear, method: telograf}
  - {env: linear, method: telograf_unet}
  - {env: dubins, method: telograf_unet}
  - {env: panda, method: telograf_unet}
  - {env: linear, method: telograf_e600}
  - {env: dubins, method: telograf_e600}
  - {env: pointmaze, method: telograf_e600}
  - {env: antmaze, method: telograf_e600}
  # the mazes: only gcn + flow, the MLP's and the U-Net's (the MLP did not learn their paths,
  # and a U-Net cell costs hours here)
  - {env: pointmaze, method: telograd}
  - {env: pointmaze, method: ctg}
  - {env: pointmaze, method: ltldog}
  - {env: antmaze, method: telograd}
  - {env: antmaze, method: ctg}
  - {env: antmaze, method: ltldog}
  - {env: pointmaze, method: grad}
  - {env: pointmaze, method: grad_lite}
  - {env: pointmaze, method: cem}
  - {env: antmaze, method: grad}
  - {env: antmaze, method: grad_lite}
  - {env: antmaze, method: cem}
