# Per-template breakdown (paper's radar plot, templates I-IV): every result carries its
# per-template rates; this grid gives the learned planners one evaluation each, train and val.
name: templates
grid:
  env: [linear, dubins]
  method:
    telograd: [encoder=gcn, backbone=ddpm]
    telograf: [encoder=gcn, backbone=flow]
    treelstm+flow: [encoder=treelstm, backbone=flow]
eval:
  fixed: [ode_steps=100]
