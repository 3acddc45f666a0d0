#!/bin/bash
# The encoder study (#22, docs/study.md), then every environment (#24), from start to end,
# resumably: rerun it after any stop and it goes on where it was. Seed 0 of every encoder
# first, so a partial study already compares them. ABLATE_HOME must be the same for every
# rerun (default ~/.cache/ablate). WORKERS=2 runs two cells at once with one thread each
# (more work done per hour on 2 cores; docs/benchmarks.md). Each sweep's finished cells are
# exported and reported as it ends.
set -u
workers="${WORKERS:-1}"
runs="${ABLATE_HOME:-$HOME/.cache/ablate}/runs"
export_and_report() {
  for name in study-encoders study-ode-steps study-augment study-envs; do
    [ -d "$runs/$name" ] && ablate runs "$runs/$name" --export "reports/study/runs/$name"
  done
  ablate report reports/study/runs --out reports/study
}
ablate sweep sweeps/study_encoders.yaml --workers "$workers" --only '*-s0'; export_and_report
ablate sweep sweeps/study_encoders.yaml --workers "$workers"; export_and_report
ablate sweep sweeps/study_ode_steps.yaml --workers "$workers"; export_and_report
ablate sweep sweeps/study_augment.yaml --workers "$workers"; export_and_report
# every environment (#24): the quick classical cells first, then gcn + flow per env, then the rest
ablate sweep sweeps/study_envs.yaml --workers "$workers" --only '*-grad*' --only '*-cem-*'; export_and_report
ablate sweep sweeps/study_envs.yaml --workers "$workers" --only '*-telograf-*'; export_and_report
ablate sweep sweeps/study_envs.yaml --workers "$workers"; export_and_report
