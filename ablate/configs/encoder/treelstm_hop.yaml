name: treelstm_hop     # the reference code's TreeLSTM: stacked one-hop child-sum layers (ReLU gates), mean readout
hidden: 256            # width of every layer's h and c
out_dim: 256           # width of the embedding (Linear head after the mean)
layers: 4              # stacked one-hop layers (the reference: 4)
