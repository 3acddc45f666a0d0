name: transformer
hidden: 256
out_dim: 256
layers: 3
heads: 2
ffn: 512
dropout: 0.0
max_len: 1024
attention: eager   # BERT's attention: eager (faster here for short sequences) | sdpa
