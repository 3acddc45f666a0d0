# Defaults of `ablate fit` and `ablate eval`. Override any key as key=value on the command
# line; a bare group name (encoder=treelstm) selects configs/<group>/<name>.yaml.
seed: 0  # seeds training (Lightning seed_everything) and the evaluation's sampling
scale: cpu            # preset applied first: cpu (small, minutes on a laptop), study (the encoder study, hours) or paper
encoder: gcn          # group: gcn | gat | gin | graph_transformer | gru | transformer | treelstm | treelstm_hop | lm | goal
backbone: flow        # group: flow | ddpm | ctg | ltldog
protocol: strict      # preset applied after the groups: strict (this project's: canonical operand order, exact executed score) | paper (the reference code's: configs/protocol/paper.yaml)
env: linear           # group: linear | dubins | pointmaze | antmaze | panda (mazes: pip install -e ".[maze]"; panda: ".[panda]")
data:
  path: ""            # a dataset folder; empty: build/find the one these settings describe
  n_specs: 2000  # specifications generated (80% train, 20% val)
  demos_per_spec: 2  # demonstrations (solved start states) per specification
  seed: 0  # seed of the generated specifications and starts
  workers: 2  # processes generating demonstrations (the data do not depend on it)
  device: auto        # where the demonstration solver runs if the dataset is made: auto (cuda where available) | cpu | cuda
  augment_k: 0        # OOD augmentation in training: each train formula gets copies with 1..k duplicated &/| operands (0: none)
  augment_variants: 4 # how many augmented copies per train formula (an item reads the original or one copy)
  template_ratios: [1, 1, 1, 1]  # relative shares of single, multi, sequential, partial (uniform: spec i is template i % 4; else drawn at random; the reference's: [1, 3, 2, 4])
  sequential_windows: budgeted   # the sequential template's nested F windows: budgeted (fit the horizon together) | reference (each ta ~ U{0..7}, tb ~ U{H-8..H-1} at horizon H = 64, a stay per goal; not the mazes)
model:
  net: unet           # the backbone's network: unet (the paper's temporal U-Net) | mlp (residual MLP, far cheaper per call)
  dim: 32             # base width: U-Net channels dim x (1, 2, 4, 8); MLP hidden width 16 x dim
  x0_dim: 32          # width of the initial-state embedding beside the encoder's
  knots: 0            # K > 0: the backbone generates K knots, interpolated to the horizon (a deviation from the paper; unguided backbones); 0: all T rows
  knot_interpolation: linear  # how knots become the T rows: linear | cubic (natural spline)
  attention: false    # true: a residual, pre-norm LinearAttention after every U-Net level's blocks (the reference's; needs net=unet)
  channel_weights: null  # per-channel loss weights in row order (controls, then next states), divided by their mean; null: uniform
  states_only: false  # true: rows of the next positions (x, y) only, the env's tracker finds the controls (the reference's --partial_xy; simulated mazes, unguided backbones)
optim:
  lr: 5.0e-4  # Adam learning rate at the start
  final_lr: 5.0e-5    # reached by cosine decay at decay_fraction of training, then constant
  decay_fraction: 0.9  # fraction of training over which the lr decays to final_lr
trainer:
  max_epochs: 40  # epochs to train
  max_time: null      # optional wall-clock limit, DD:HH:MM:SS (Lightning's max_time)
  batch_size: 256  # demonstrations per training step
  accelerator: auto  # Lightning accelerator: auto | cpu | gpu
  devices: 1  # devices to train on (> 1: DDP)
  precision: auto     # auto: bf16-mixed where bf16 is native (AMX / AVX-512 BF16 CPUs, bf16 GPUs), else 32-true
  compile: false      # torch.compile the network for training steps (CPU bf16: ~1.2x faster steps, after 1-2.5 min of compiling)
  num_workers: 0  # DataLoader worker processes (0: load in the training process)
  val_every_n_epochs: 1  # val loss (and the best checkpoint) every N epochs; last.ckpt is written every epoch either way
  snapshot_every_n_epochs: 0  # also keep checkpoints/epoch-NNNN.ckpt every N epochs (0: none), for learning curves
  log_every_n_steps: 10  # training-loss rows in logs/metrics.csv every N steps
  spec_batches: false # true: a training batch holds each of its specifications' demonstrations side by side (half the formulas to encode); false: items drawn one by one at random (the reference's)
eval:
  n_specs: 64         # per split
  samples: 256        # trajectories sampled per specification; the best is kept
  ode_steps: 10       # sampling steps (flow: Euler steps; ddpm: strided steps)
  ood: 0              # OOD augmentation k (0: none)
  refine_steps: 0     # gradient steps on smooth robustness from the best samples (0: none)
  refine_keep: 64     # how many of the best samples are refined
  refine_lr: 0.05  # step size of refinement's gradient steps
  refine_stop_rho: null  # stop refining once a plan's exact robustness reaches this (null: all steps)
  refine_check_every: 5  # refinement steps between those checks
  precision: auto     # sampling: auto | bf16 | fp32 (the network only; rollouts and scores are fp32)
  device: auto        # where eval, plan and the classical methods run: auto (cuda where available; cpu for trainer.accelerator=cpu) | cpu | cuda
  splits: [train, val]  # the splits evaluated: [train, val], [val], ...
  specs: solved       # solved: the first n_specs with a demonstration, from its start | all: the first n_specs, solved or not, from their own starts
  checkpoint: last    # the weights evaluated: last | best | epoch-NNNN (a snapshot, see trainer.snapshot_every_n_epochs)
  shuffle_operands: false  # true: every &/| node's operands permuted at random, recursively, after the OOD copies (the reference's validation order)
  formula_seed: 0     # seed of the evaluated formulas' variants (OOD copies, shuffled operands), with each specification's index and text; not the training seed
  rank: robustness    # which sampled plan is executed: robustness (the best exact robustness, the paper's choice) | feasible (mazes: plans whose own states satisfy first, then those with fewer planned positions inside walls, then robustness)
  paper_tau: null     # temperature of the paper's score (satisfaction_paper); null: the reference's per env (10 linear/dubins, 5000 mazes, 500 panda)
logger:
  wandb: offline      # online | offline | disabled
run:
  dir: ""             # default: $ABLATE_HOME/runs/<encoder>-<backbone>[-<net>]-<env>-<scale>-s<seed>
  resume: false       # true: continue a used run.dir from checkpoints/last.ckpt (the same model settings)
  overwrite: false    # true: delete a used run.dir first (its checkpoints, logs and results)
