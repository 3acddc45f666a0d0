# Out-of-distribution specifications (paper's OOD study): each and/or node gets k deep copies
# of random children (meaning unchanged, more nodes); the four encoders are trained once and
# evaluated at k = 0, 1, 3, 5, 8 on val.
name: ood
fixed: [env=linear, backbone=flow]
grid:
  encoder: [gcn, gru, transformer, treelstm]
eval:
  fixed: [split=val, ode_steps=10]
  grid: {ood: [0, 1, 3, 5, 8]}
