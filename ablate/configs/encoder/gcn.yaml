name: gcn
hidden: 256  # width of the encoder's hidden layers (GCNConv channels)
out_dim: 256  # size of the formula embedding the backbone is conditioned on
layers: 4  # GCNConv message-passing layers
last_activation: relu  # after the last GCNConv: relu (this project's) | none (the reference's: ReLU between layers only)
readout: linear        # linear: mean over the nodes, then Linear(hidden, out_dim) | mean: the mean is the embedding, last layer out_dim wide (the reference's)
