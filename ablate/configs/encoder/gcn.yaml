name: gcn
hidden: 256  # width of the encoder's hidden layers (GCNConv channels)
out_dim: 256  # size of the formula embedding the backbone is conditioned on
layers: 4  # GCNConv message-passing layers
