# Does flow + refinement beat Grad on Dubins too? The same protocol as baselines_linear.yaml
# (64 val specifications, scale=cpu runs fitted if missing, the default 2,000-specification
# Dubins dataset built if missing): `ablate compare sweeps/compare/refine_dubins.yaml`.
# "stop": the early stop at exact robustness 0.05 after every step; refinement: the best 16
# samples, lr 0.1, at most 100 steps.
name: refine-dubins
fit: [env=dubins, scale=cpu]
eval: [split=val, n_specs=64, samples=256]
baseline: grad
methods:
  grad_lite: {method: grad_lite}
  grad: {method: grad}
  grad + stop: {method: grad, settings: [stop_rho=0.05, check_every=1]}
  cem: {method: cem}
  flow (10 steps): {fit: [], eval: [ode_steps=10]}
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
