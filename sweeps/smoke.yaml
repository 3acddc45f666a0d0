# A tiny grid that runs end to end in a couple of minutes on a CPU (CI runs it): its own
# 40-specification Linear dataset, two encoders with flow plus a classical baseline, each
# evaluated at 2 and 10 ODE steps. `ablate sweep sweeps/smoke.yaml && ablate report`.
name: smoke
fixed: [env=linear, data.n_specs=40, data.workers=1, model.dim=8, model.x0_dim=8, encoder.hidden=32,
        encoder.out_dim=32, trainer.max_epochs=2, trainer.batch_size=32, eval.n_specs=4, eval.samples=16,
        eval.ode_steps=2, logger.wandb=disabled]
grid:
  method:
    gcn+flow: [encoder=gcn, backbone=flow]
    gru+flow: [encoder=gru, backbone=flow]
    grad_lite: [method=grad_lite]
eval:
  fixed: [n_specs=4, samples=16]
  grid: {ode_steps: [2, 10]}
