# Every method of the paper's main comparison on the same 64 Linear val specifications
# (issue #5): `ablate compare sweeps/compare/baselines_linear.yaml`. Trained entries use the built-in
# CPU scale (dim 16, 40 epochs on the default 2,000-spec dataset) and are fitted if missing;
# `flow` entries share the run `ablate fit` makes by default.
name: baselines-linear
fit: [env=linear, scale=cpu]
eval: [split=val, n_specs=64, samples=256]
methods:
  grad_lite: {method: grad_lite}
  grad: {method: grad}
  cem: {method: cem}
  ctg: {fit: [encoder=goal, backbone=ctg], eval: [ode_steps=100]}
  ltldog: {fit: [encoder=goal, backbone=ltldog], eval: [ode_steps=100]}
  ddpm: {fit: [backbone=ddpm], eval: [ode_steps=100]}
  flow (100 steps): {fit: [], eval: [ode_steps=100]}
  flow (10 steps): {fit: [], eval: [ode_steps=10]}
  flow (10 steps) + refinement: {fit: [], eval: [ode_steps=10, refine_steps=30]}
