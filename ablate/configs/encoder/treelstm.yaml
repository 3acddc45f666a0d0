name: treelstm
hidden: 256
out_dim: 256
