name: flow
train_steps: 100
