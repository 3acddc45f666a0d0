# The ODE-step study (#22), scale=study: one GCN + flow model on Linear (the paper used Dubins;
# docs/study.md says why Linear here), sampled with 100 down to 1 Euler steps, train and val.
# `ablate sweep sweeps/study_ode_steps.yaml`, resumable.
name: study-ode-steps
fixed: [env=linear, backbone=flow, encoder=gcn, scale=study, encoder.hidden=64, encoder.out_dim=64, logger.wandb=disabled]
eval:
  grid: {ode_steps: [100, 50, 25, 5, 3, 2, 1]}   # 10 is the fit's own evaluation
