# #43 item 4, a second env: gcn and gru + flow on Dubins at the reference's protocol
# (protocol=paper: its template quotas and sequential windows, its encoders at width 256) on
# 10,000 Dubins specifications (scale=study: the MLP planner, 150 epochs), three seeds. Every
# trained model is scored under both protocols, on every specification of the first 256 train
# and 256 val (specs=all, 1024 samples, 10 Euler steps): (a) the fit's own evaluation, operands
# shuffled, both scores recorded; (b) the sweep's, canonical operand order, train and val.
# Cost on the 2-core EPYC (docs/benchmarks.md, #43 item 1): GCN about 0.4 h a seed of training,
# GRU about 2.6 h, before the evaluations. `ablate sweep sweeps/study_paper_dubins.yaml`, resumable.
name: study-paper-dubins
fixed: [env=dubins, backbone=flow, scale=study, protocol=paper, logger.wandb=disabled, eval.specs=all,
        trainer.spec_batches=false]
grid:
  encoder: [gcn, gru]
seeds: [0, 1, 2]
eval:
  fixed: [shuffle_operands=false, specs=all]
  grid:
    scored:
      canonical: ["splits=[train,val]"]
