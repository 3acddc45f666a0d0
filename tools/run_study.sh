#!/bin/bash
# The encoder study (#22, docs/study.md) from start to end, resumably: rerun it after any stop
# and it goes on where it was. Seed 0 of every encoder first, so a partial study already
# compares them. ABLATE_HOME must be the same for every rerun (default ~/.cache/ablate).
set -u
ablate sweep sweeps/study_encoders.yaml --only '*-s0'
ablate sweep sweeps/study_encoders.yaml
ablate sweep sweeps/study_ode_steps.yaml
ablate sweep sweeps/study_augment.yaml
runs="${ABLATE_HOME:-$HOME/.cache/ablate}/runs"
for name in study-encoders study-ode-steps study-augment; do
  [ -d "$runs/$name" ] && ablate runs "$runs/$name" --export "reports/study/runs/$name"
done
ablate report reports/study/runs --out reports/study --no-scenes
