# ODE-step ablation (paper, Dubins): one trained GCN + flow model, sampled with 100 down to 1
# Euler steps; only the evaluation changes, so the model is trained once.
name: ode_steps
fixed: [env=dubins, encoder=gcn, backbone=flow]
eval:
  grid: {ode_steps: [100, 50, 25, 10, 5, 3, 2, 1]}
