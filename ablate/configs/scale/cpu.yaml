# Small and quick: the built-in default, trained on a CPU in minutes.
model: {dim: 16}
trainer: {max_epochs: 40}
eval: {n_specs: 64, samples: 256, ode_steps: 10}
