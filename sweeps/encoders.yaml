# Encoder comparison (paper Fig. 3): four STL encoders with flow matching on Linear and
# Dubins, train and val satisfaction. `ablate sweep sweeps/encoders.yaml [--set scale=paper]`.
name: encoders
fixed: [backbone=flow]
grid:
  env: [linear, dubins]
  encoder: [gcn, gru, transformer, treelstm]
eval:
  fixed: [ode_steps=100]
