# Every method of the paper's main comparison on the same 64 Linear val specifications
# (issue #5): `ablate compare sweeps/compare/baselines_linear.yaml`. Trained entries use the built-in
# CPU scale (dim 16, 40 epochs on the default 2,000-spec dataset) and are fitted if missing;
# `flow` entries share the run `ablate fit` makes by default, `flow-mlp` entries the run of
# `ablate fit model.net=mlp` (the same flow matching with a residual MLP for the U-Net).
# "stop": Grad's / refinement's early stop at exact robustness 0.05, checked after every step
# (refinement: the best 16 samples, lr 0.1, at most 100 steps).
name: baselines-linear
fit: [env=linear, scale=cpu]
eval: [split=val, n_specs=64, samples=256]
baseline: grad                # the "x grad's median" column divides by this entry's runtime
methods:
  grad_lite: {method: grad_lite}
  grad: {method: grad}
  grad + stop: {method: grad, settings: [stop_rho=0.05, check_every=1]}
  cem: {method: cem}
  ctg: {fit: [encoder=goal, backbone=ctg], eval: [ode_steps=100]}
  ltldog: {fit: [encoder=goal, backbone=ltldog], eval: [ode_steps=100]}
  ddpm: {fit: [backbone=ddpm], eval: [ode_steps=100]}
  flow (100 steps): {fit: [], eval: [ode_steps=100]}
  flow (10 steps): {fit: [], eval: [ode_steps=10]}
  flow (10 steps) + refinement: {fit: [], eval: [ode_steps=10, refine_steps=30]}
  flow (1 step, 64 samples) + refinement, stop:
    fit: []
    eval: [ode_steps=1, samples=64, refine_steps=100, refine_keep=16, refine_lr=0.1, refine_stop_rho=0.05, refine_check_every=1]
  flow-mlp (10 steps): {fit: [model.net=mlp], eval: [ode_steps=10]}
  flow-mlp (10 steps, 16 samples) + refinement, stop:
    fit: [model.net=mlp]
    eval: [ode_steps=10, samples=16, refine_steps=100, refine_keep=16, refine_lr=0.1, refine_stop_rho=0.05, refine_check_every=1]
  flow-mlp (1 step, 64 samples) + refinement, stop:
    fit: [model.net=mlp]
    eval: [ode_steps=1, samples=64, refine_steps=100, refine_keep=16, refine_lr=0.1, refine_stop_rho=0.05, refine_check_every=1]
  # the same two with a second training seed (another run, other sampling noise)
  flow-mlp seed 1 (10 steps, 16 samples) + refinement, stop:
    fit: [model.net=mlp, seed=1]
    eval: [ode_steps=10, samples=16, refine_steps=100, refine_keep=16, refine_lr=0.1, refine_stop_rho=0.05, refine_check_every=1]
  flow-mlp seed 1 (1 step, 64 samples) + refinement, stop:
    fit: [model.net=mlp, seed=1]
    eval: [ode_steps=1, samples=64, refine_steps=100, refine_keep=16, refine_lr=0.1, refine_stop_rho=0.05, refine_check_every=1]
