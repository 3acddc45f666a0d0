name: gin
hidden: 256  # width of the encoder's hidden layers (GINConv channels)
out_dim: 256  # size of the formula embedding the backbone is conditioned on
layers: 4  # GINConv message-passing layers
