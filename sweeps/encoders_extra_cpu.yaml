# The encoders of #26 beside gcn at CPU scale, under the settings of encoders_linear_cpu.yaml:
# gcn, gat, gin, graph_transformer and lm (frozen all-MiniLM-L6-v2; needs the lm extra) over the
# plain text and over the spelled-out text, with flow matching on the default 2,000-specification
# Linear dataset (scale=cpu, the default: U-Net width 16, 40 epochs), train and val satisfaction
# of 64 specifications each at 1024 samples and 10 Euler steps (docs/results.md):
# `ablate sweep sweeps/encoders_extra_cpu.yaml && ablate report $ABLATE_HOME/runs/encoders-extra-cpu --no-scenes`.
name: encoders-extra-cpu
fixed: [env=linear, backbone=flow, logger.wandb=disabled]
grid:
  encoder:
    gcn: [encoder=gcn]
    gat: [encoder=gat]
    gin: [encoder=gin]
    graph_transformer: [encoder=graph_transformer]
    lm: [encoder=lm]
    lm_spelled: [encoder=lm, encoder.text=spelled]   # the formula in English words
eval:
  fixed: [samples=1024, ode_steps=10]
