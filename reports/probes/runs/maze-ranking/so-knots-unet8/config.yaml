seed: 0
scale: study
encoder:
  name: gcn
  hidden: 64
  out_dim: 64
  layers: 4
  last_activation: relu
  readout: linear
backbone:
  name: flow
  train_steps: 100
protocol: strict
env:
  name: pointmaze
data:
  path: /work/ah-maze/data/pointmaze-n1000-d2-s0
  n_specs: 10000
  demos_per_spec: 2
  seed: 0
  workers: 2
  device: auto
  augment_k: 0
  augment_variants: 4
  template_ratios:
  - 1
  - 1
  - 1
  - 1
  sequential_windows: budgeted
model:
  net: unet
  dim: 8
  x0_dim: 32
  knots: 64
  knot_interpolation: linear
  attention: false
  channel_weights: null
  states_only: true
optim:
  lr: 0.002
  final_lr: 5.0e-05
  decay_fraction: 0.9
trainer:
  max_epochs: 40
  max_time: null
  batch_size: 64
  accelerator: auto
  devices: 1
  precision: 32-true
  compile: false
  num_workers: 0
  val_every_n_epochs: 1
  snapshot_every_n_epochs: 0
  log_every_n_steps: 10
  spec_batches: false
eval:
  n_specs: 128
  samples: 256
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
  - val
  specs: solved
  checkpoint: last
  shuffle_operands: false
  formula_seed: 0
  rank: robustness
  paper_tau: null
logger:
  wandb: disabled
run:
  dir: /work/ah-maze/runs/so-knots-unet8
  resume: false
  overwrite: false
