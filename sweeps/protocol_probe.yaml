# #41's measured answer at CPU scale: GCN and GRU at the reference's width (256, protocol=paper)
# on the protocol=paper Linear data (template quotas 1:3:2:4, the reference's windows), seed 0.
# Each fit ends with the paper's validation (operands shuffled, every score recorded: ours on
# the executed rollout, and the reference's on the predicted states); the sweep's evaluation
# scores the same model on val in canonical order. docs/study.md says what it measured.
name: protocol-probe
fixed: [env=linear, backbone=flow, protocol=paper, logger.wandb=disabled, eval.n_specs=256]
grid:
  encoder: [gcn, gru]
eval:
  fixed: [split=val, shuffle_operands=false]
