# The encoder study rerun like for like (#43): the reference's protocol (protocol=paper: its
# template quotas and sequential windows, its encoders at width 256) on 10,000 Linear
# specifications (scale=study: the MLP planner, 150 epochs), five encoders x flow, three seeds.
# Every trained model is scored under both protocols, on every specification of the first 256
# train and 256 val (specs=all, 1024 samples, 10 Euler steps):
#   (a) the fit's own evaluation: operands shuffled (eval.shuffle_operands=true), both scores
#       recorded (satisfaction: ours, exact on the executed rollout; satisfaction_paper: the
#       reference's, on the predicted states);
#   (b) the sweep's: canonical operand order, train and val; and OOD k = 1, 3, 5, 8 on val
#       (the same variants for every encoder and seed: eval.formula_seed).
# `ablate sweep sweeps/study_paper.yaml`, resumable; docs/study.md says what it measured.
name: study-paper
fixed: [env=linear, backbone=flow, scale=study, protocol=paper, logger.wandb=disabled, eval.specs=all,
        trainer.spec_batches=false]
grid:
  encoder:                 # OOD k = 8 gives formulas of up to ~1,450 tokens: the transformer's
    gcn: [encoder=gcn]     # position table is made long enough (as in study_encoders.yaml)
    gru: [encoder=gru]
    transformer: [encoder=transformer, encoder.max_len=4096]
    treelstm: [encoder=treelstm]
    treelstm_hop: [encoder=treelstm_hop]
seeds: [0, 1, 2]
eval:
  fixed: [shuffle_operands=false, specs=all]
  grid:
    scored:
      canonical: ["splits=[train,val]"]
      ood1: [split=val, ood=1]
      ood3: [split=val, ood=3]
      ood5: [split=val, ood=5]
      ood8: [split=val, ood=8]
