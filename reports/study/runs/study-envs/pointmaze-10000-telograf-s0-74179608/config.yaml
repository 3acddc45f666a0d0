seed: 0
scale: study
encoder:
  name: gcn
  hidden: 64
  out_dim: 64
  layers: 4
backbone:
  name: flow
  train_steps: 100
env:
  name: pointmaze
data:
  path: /work/main/.ablate_home/data/pointmaze-n10000-d2-s0
  n_specs: 10000
  demos_per_spec: 2
  seed: 0
  workers: 2
  device: auto
  augment_k: 0
  augment_variants: 4
model:
  net: mlp
  dim: 32
  x0_dim: 32
optim:
  lr: 0.0005
  final_lr: 5.0e-05
  decay_fraction: 0.9
trainer:
  max_epochs: 150
  max_time: null
  batch_size: 256
  accelerator: auto
  devices: 1
  precision: 32-true
  compile: false
  num_workers: 0
  val_every_n_epochs: 1
  snapshot_every_n_epochs: 0
  log_every_n_steps: 10
eval:
  n_specs: 256
  samples: 1024
  ode_steps: 10
  ood: 0
  refine_steps: 0
  refine_keep: 64
  refine_lr: 0.05
  refine_stop_rho: null
  refine_check_every: 5
  precision: fp32
  device: auto
  splits:
  - train
  - val
  checkpoint: last
logger:
  wandb: disabled
run:
  dir: /work/main/.ablate_home/runs/study-envs/pointmaze-10000-telograf-s0-74179608
  resume: true
  overwrite: false
