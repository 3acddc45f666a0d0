# OOD augmentation in training (#22; the paper has no such axis), scale=study: GCN and GRU with
# flow on Linear, every training formula also read as copies with 1..k duplicated and/or
# operands (data.augment_k=3), seed 0 (the budget's); evaluated like sweeps/study_encoders.yaml (train and
# val at k = 0 by the fit, val at k = 1, 3, 5, 8 here), so the two files' OOD curves compare.
# `ablate sweep sweeps/study_augment.yaml`, resumable.
name: study-augment
fixed: [env=linear, backbone=flow, scale=study, encoder.hidden=64, encoder.out_dim=64, data.augment_k=3, logger.wandb=disabled]
grid:
  encoder: [gcn, gru]
eval:
  fixed: [split=val]
  grid: {ood: [1, 3, 5, 8]}
