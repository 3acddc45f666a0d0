name: graph_transformer
hidden: 256  # width of the encoder's hidden layers
out_dim: 256  # size of the formula embedding the backbone is conditioned on
layers: 4  # TransformerConv message-passing layers
heads: 4  # attention heads per layer
