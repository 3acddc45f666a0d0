name: gat
hidden: 256  # width of the encoder's hidden layers (heads x hidden/heads channels)
out_dim: 256  # size of the formula embedding the backbone is conditioned on
layers: 4  # GATv2Conv message-passing layers
heads: 4  # attention heads per layer (hidden must divide by it)
