# The classical planners over every specification (#24): sweeps/study_envs.yaml scores the
# specifications with a demonstration, from the start its solver did best from, and that
# solver is gradient descent, as Grad is; here Grad, Grad-lite and CEM score the first 256
# val specifications of each dataset whether solved or not, each from its own start
# (eval.specs=all), beside their study_envs.yaml rates (the report's "Every specification"
# section). The learned runs: `ablate eval run=DIR split=val specs=all`.
# `ablate sweep sweeps/study_all_specs.yaml [--only 'panda-*']`, resumable.
name: study-all-specs
fixed: [scale=study, logger.wandb=disabled]
grid:
  env: [linear, dubins, panda]
  data.n_specs: [10000, 10000, 4000]
  method:
    grad: [method=grad]
    grad_lite: [method=grad_lite]
    cem: [method=cem]
zip: [[env, data.n_specs]]
eval:
  fixed: [split=val, specs=all]
