# The encoder study's scale (#22): every model trained, on this project's 2-core CPU, to the
# paper's protocol of evaluation (256 train and 256 val specifications, 1024 samples). Why these
# values (measured learning curves): docs/study.md. fp32 on every CPU, so a study resumed on a
# CPU with native bf16 trains and samples the same arithmetic as one begun without it.
data: {n_specs: 10000}
model: {net: mlp, dim: 32}
trainer: {max_epochs: 150, precision: 32-true, compile: false}
eval: {n_specs: 256, samples: 1024, ode_steps: 10, precision: fp32}
