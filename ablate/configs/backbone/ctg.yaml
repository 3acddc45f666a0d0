# CTG: flow matching (trained as `flow`) guided at sampling by relu(margin - rho) of the rollout.
# Pair it with encoder=goal (the paper's CTG sees goals and obstacles, not the formula).
name: ctg
train_steps: 100
guide_steps: 10     # guide during the last guide_steps Euler steps
guide_iters: 3      # gradient steps per guided Euler step
guide_lr: 0.1
guide_scale: 1.0    # 0 reproduces the unguided samples exactly
margin: 0.5
tau: 20.0           # smooth robustness temperature of the guidance cost
