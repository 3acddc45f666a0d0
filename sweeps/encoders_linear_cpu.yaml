# The encoder comparison at CPU scale (the README's figure): the four STL encoders with flow
# matching on the default 2,000-specification Linear dataset (scale=cpu: U-Net width 16,
# 40 epochs), train and val satisfaction of 64 specifications each at 1024 samples and 10
# Euler steps. About half an hour on 2 cores:
# `ablate sweep sweeps/encoders_linear_cpu.yaml && ablate report`.
name: encoders-linear-cpu
fixed: [env=linear, backbone=flow, logger.wandb=disabled]
grid:
  encoder: [gcn, gru, transformer, treelstm]
eval:
  fixed: [samples=1024, ode_steps=10]
