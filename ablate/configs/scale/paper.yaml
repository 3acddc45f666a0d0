# The paper's sizes (REFERENCE.md): 40k specifications, 1000 epochs, 256 x 1024 evaluation.
data: {n_specs: 40000}
model: {dim: 32}
trainer: {max_epochs: 1000, batch_size: 256}
eval: {n_specs: 256, samples: 1024, ode_steps: 100}
