name: gru
hidden: 256  # GRU hidden state size
out_dim: 256  # size of the formula embedding the backbone is conditioned on
layers: 4  # stacked GRU layers over the infix tokens
