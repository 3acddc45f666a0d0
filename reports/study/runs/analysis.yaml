# The study's declared comparisons (reports/analysis.py says the format): `ablate report
# reports/study/runs` reads this file; a paired row takes the first declaration it matches,
# Holm runs within each family, the TOST at the margin, and the verdict follows from both.
margin: 0.05                     # equivalence margin of every comparison unless its own says
hardware: "2-core AMD EPYC CPU, fp32 (docs/study.md)"   # where these runs were timed
specs: solved                    # this study scored the specifications with a demonstration (its
                                 # study_all_specs.yaml runs, every one, are in the last section)
comparisons:
  # primary endpoint: the sequence and tree encoders against GCN, Linear val, both seeds
  - family: encoders vs GCN (val)
    table: encoders
    reference: gcn
    compared: [gru, transformer, treelstm]
    where: {reference_label: "gcn [study-encoders]", split: val, ood: 0}
    primary: true
  - family: encoders vs GCN (train)
    table: encoders
    reference: gcn
    compared: [gru, transformer, treelstm]
    where: {reference_label: "gcn [study-encoders]", split: train, ood: 0}
  # OOD: each encoder's change from k = 0 against GCN's, and on the specs both solved at k = 0
  - family: OOD encoders vs GCN
    table: ood_interaction
    reference: gcn
    where: {reference_label: "gcn [study-encoders]", split: val}
  - family: OOD change from k = 0
    table: ood
    where: {split: val}
  # the main comparison: every method against TeLoGraF (Fast), GCN + flow at 10 steps, per env
  - family: methods vs TeLoGraF Fast, Linear
    table: methods
    where: {env: linear, split: val}
  - family: methods vs TeLoGraF Fast, Dubins
    table: methods
    where: {env: dubins, split: val}
  - family: methods vs TeLoGraF Fast, Panda
    table: methods
    where: {env: panda, split: val}
  - family: ODE steps vs the most
    table: ode_steps
    where: {split: val}
