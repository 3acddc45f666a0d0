"""STL encoders (GCN, GRU, Transformer, TreeLSTM, goal-only): arrive with issue #4."""
