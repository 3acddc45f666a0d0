name: gin
hidden: 256
out_dim: 256
layers: 4
