name: treelstm
hidden: 256  # Tree-LSTM cell state size
out_dim: 256  # size of the formula embedding the backbone is conditioned on
