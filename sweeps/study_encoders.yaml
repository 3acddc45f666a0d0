# The encoder study (#22), scale=study: the four STL encoders of the paper with flow matching on
# Linear (10,000 specifications), two seeds. Each cell's fit ends with the paper's protocol
# (256 train and 256 val specifications, 1024 samples, 10 Euler steps): the encoder comparison
# and, from the same results, the per-template rates. The sweep's evaluations are the OOD study:
# the same trained models on val formulas whose and/or nodes carry k duplicated operands.
# `ablate sweep sweeps/study_encoders.yaml`, resumable; docs/study.md says what it measured.
name: study-encoders
fixed: [env=linear, backbone=flow, scale=study, encoder.hidden=64, encoder.out_dim=64, logger.wandb=disabled]
grid:
  encoder:                 # OOD k = 8 gives Linear val formulas of up to ~1,450 tokens: the
    gcn: [encoder=gcn]     # transformer's position table is made long enough (positions past
    gru: [encoder=gru]     # the ~40 tokens of training formulas stay untrained, as in the paper)
    transformer: [encoder=transformer, encoder.max_len=4096]
    treelstm: [encoder=treelstm]
seeds: [0, 1]
eval:
  fixed: [split=val]
  grid: {ood: [1, 3, 5, 8]}
