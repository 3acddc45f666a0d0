name: flow
train_steps: 100  # time discretisation of training: t = k / train_steps, k uniform in 0..train_steps-1
