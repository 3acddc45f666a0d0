# The like-for-like rerun's declared comparisons (#43; reports/analysis.py says the format):
# `ablate report reports/study/runs/study-paper --out reports/study/paper` reads this file.
# Every evaluation of this study scores every specification (eval.specs=all).
margin: 0.05
hardware: "2-core AMD EPYC CPU, fp32 (docs/study.md)"
specs: all
comparisons:
  # the primary endpoint, once the sequence and tree encoders have run: each against GCN, val,
  # under the paper's protocol (operands shuffled) and under ours (canonical order)
  - family: encoders vs GCN, shuffled operands (val)
    table: encoders
    reference: gcn
    where: {reference_label: "gcn + shuffled operands", split: val, ood: 0}
    primary: true
  - family: encoders vs GCN, canonical order (val)
    table: encoders
    reference: gcn
    where: {reference_label: "gcn", split: val, ood: 0}
  - family: encoders vs GCN (train)
    table: encoders
    reference: gcn
    where: {split: train, ood: 0}
  - family: OOD encoders vs GCN
    table: ood_interaction
    reference: gcn
    where: {split: val}
  - family: OOD change from k = 0
    table: ood
    where: {split: val}
  - family: ODE steps vs 100 (GCN, val)
    table: ode_steps
    reference: "100"
    where: {split: val}
