# The paper's main comparison (Fig. 2): every method in every environment built so far, val
# satisfaction and runtime per specification. Here: `ablate sweep sweeps/main.yaml` (scale=cpu,
# the default); on GPUs: `ablate sweep sweeps/main.yaml --set scale=paper --workers 8`.
# The mazes are simulated (no differentiable dynamics), so Grad, CEM and CTG have no cell
# there, as in the paper. Mazes need `pip install -e ".[maze]"`, Panda ".[panda]".
name: main
grid:
  env: [linear, dubins, pointmaze, antmaze, panda]
  method:
    grad_lite: [method=grad_lite]
    grad: [method=grad]
    cem: [method=cem]
    ctg: [encoder=goal, backbone=ctg]
    ltldog: [encoder=goal, backbone=ltldog]
    telograd: [encoder=gcn, backbone=ddpm]
    telograf: [encoder=gcn, backbone=flow]
exclude:
  - {env: pointmaze, method: grad_lite}
  - {env: pointmaze, method: grad}
  - {env: pointmaze, method: cem}
  - {env: pointmaze, method: ctg}
  - {env: antmaze, method: grad_lite}
  - {env: antmaze, method: grad}
  - {env: antmaze, method: cem}
  - {env: antmaze, method: ctg}
eval:
  fixed: [split=val]
  grid: {ode_steps: [100, 10]}   # TeLoGraF at 10 steps is the paper's "Fast"
