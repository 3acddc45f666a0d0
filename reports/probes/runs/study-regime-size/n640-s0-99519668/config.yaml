seed: 0
scale: cpu
encoder:
  name: gcn
  hidden: 256
  out_dim: 256
  layers: 5
  last_activation: none
  readout: mean
backbone:
  name: flow
  train_steps: 100
protocol: paper
env:
  name: linear
data:
  path: /work/ah-study/data/linear-n640-d2-s0-t1.3.2.4-wreference
  n_specs: 640
  demos_per_spec: 2
  seed: 0
  workers: 2
  device: auto
  augment_k: 0
  augment_variants: 4
  template_ratios:
  - 1
  - 3
  - 2
  - 4
  sequential_windows: reference
model:
  net: unet
  dim: 32
  x0_dim: 32
  knots: 0
  knot_interpolation: linear
  attention: false
  channel_weights: null
  states_only: false
optim:
  lr: 0.0005
  final_lr: 5.0e-05
  decay_fraction: 0.9
trainer:
  max_epochs: 750
  max_time: null
  batch_size: 256
  accelerator: auto
  devices: 1
  precision: 32-true
  compile: false
  num_workers: 0
  val_every_n_epochs: 10
  snapshot_every_n_epochs: 250
  log_every_n_steps: 10
  spec_batches: false
eval:
  n_specs: 256
  samples: 256
  ode_steps: 10
  ood: 0
  refine_steps: 0
  refine_keep: 64
  refine_lr: 0.05
  refine_stop_rho: null
  refine_check_every: 5
  precision: auto
  device: auto
  splits:
  - train
  - val
  specs: solved
  checkpoint: last
  shuffle_operands: true
  formula_seed: 0
  rank: robustness
  paper_tau: null
logger:
  wandb: disabled
run:
  dir: /work/ah-study/runs/study-regime-size/n640-s0-99519668
  resume: true
  overwrite: false
