name: transformer
hidden: 256  # BERT hidden size
out_dim: 256  # size of the formula embedding the backbone is conditioned on
layers: 3  # BERT encoder layers
heads: 2  # attention heads per layer
ffn: 512  # width of each layer's feed-forward block
dropout: 0.0  # dropout of attention and hidden states
max_len: 1024  # longest token sequence accepted (position embeddings)
attention: eager   # BERT's attention: eager (faster here for short sequences) | sdpa
