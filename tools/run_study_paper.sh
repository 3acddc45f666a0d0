#!/bin/bash
# The encoder study rerun like for like (#43, docs/study.md), resumably: rerun it after any stop
# and it goes on where it was. GCN's three seeds first (the cheapest encoder: the three at once took
# 80 minutes on this 2-core CPU), then the ODE-step evaluations of those same models (item 5: 100 ... 1 Euler
# steps on val, shuffled operands as the fit's own 10-step evaluation), then every other
# encoder, seed 0 first, so a partial study already compares them, then Dubins (item 4). ABLATE_HOME must be the same
# for every rerun. WORKERS=3 trains GCN's three seeds at once, one thread each. Finished cells
# are exported and the report rebuilt after each step.
set -u
workers="${WORKERS:-1}"
runs="${ABLATE_HOME:-$HOME/.cache/ablate}/runs"
export_and_report() {
  for name in study-paper study-paper-dubins; do
    [ -d "$runs/$name" ] && ablate runs "$runs/$name" --export "reports/study/runs/$name"
  done
  ablate report reports/study/runs --out reports/study
}
ablate sweep sweeps/study_paper.yaml --workers "$workers" --only 'gcn-*'; export_and_report
for run in "$runs"/study-paper/gcn-s*; do  # a seed's every step count before the next seed's
  for steps in 100 50 25 5 3 2 1; do  # 10 is the fit's own evaluation; an evaluation done is not redone
    ablate eval run="$run" split=val specs=all samples=1024 shuffle_operands=true ode_steps="$steps"
  done
done
export_and_report
ablate sweep sweeps/study_paper.yaml --workers "$workers" --only '*-s0'; export_and_report
ablate sweep sweeps/study_paper.yaml --workers "$workers"; export_and_report
ablate sweep sweeps/study_paper_dubins.yaml --workers "$workers"; export_and_report  # item 4, a second env
