name: gat
hidden: 256
out_dim: 256
layers: 4
heads: 4
