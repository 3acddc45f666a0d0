# LTLDoG: flow matching (trained as `flow`) plus a learned STL score predictor (the formula's
# score_encoder embedding + conv net of the rows), trained jointly by MSE against clipped exact
# robustness of the env's positions of demonstrations and noised copies; at sampling, guided by
# relu(score_margin - score).
# Pair it with encoder=goal (the generative model sees goals and obstacles, not the formula).
name: ltldog
train_steps: 100  # as flow's: training time steps t = k / train_steps
guide_steps: 10     # guide during the last guide_steps Euler steps
guide_iters: 3      # gradient steps per guided Euler step
guide_lr: 0.1  # step size of each guidance gradient step
guide_scale: 1.0    # 0 reproduces the unguided samples exactly
score_encoder: gcn  # its formula encoder: any encoder (gcn, gat, gin, graph_transformer, goal, gru, transformer, treelstm, lm)
score_hidden: 64    # width of the score predictor (score encoder's hidden and output, conv, MLP)
score_layers: 3     # layers of the score encoder (where it takes layers; treelstm has none)
score_clip: 1.0     # labels: exact robustness clipped to [-score_clip, score_clip]
noise_max: 1.0      # noised copies: rows + sigma * randn, sigma ~ U(0, noise_max) (standardised)
score_weight: 1.0   # weight of the score loss beside the flow loss
score_margin: 0.05  # guidance cost relu(score_margin - score)
