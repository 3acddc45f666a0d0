name: goal
hidden: 256  # width of the per-object MLP (DeepSets over goals and obstacles)
out_dim: 256  # size of the formula embedding the backbone is conditioned on
layers: 2  # Linear+ReLU layers of the per-object MLP
