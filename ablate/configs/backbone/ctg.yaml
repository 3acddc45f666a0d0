# CTG: flow matching (trained as `flow`) guided at sampling by relu(margin - rho) of the rollout.
# Pair it with encoder=goal (the paper's CTG sees goals and obstacles, not the formula).
name: ctg
train_steps: 100  # as flow's: training time steps t = k / train_steps
guide_steps: 10     # guide during the last guide_steps Euler steps
guide_iters: 3      # gradient steps per guided Euler step
guide_lr: 0.1  # step size of each guidance gradient step
guide_scale: 1.0    # 0 reproduces the unguided samples exactly
margin: 0.5  # guidance cost relu(margin - rho): push rho above margin
tau: 20.0           # smooth robustness temperature of the guidance cost
