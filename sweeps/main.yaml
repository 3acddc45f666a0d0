# The paper's main comparison (Fig. 2): every method in every environment built so far, val
# satisfaction and runtime per specification. Here: `ablate sweep sweeps/main.yaml` (scale=cpu,
# the default); on GPUs: `ablate sweep sweeps/main.yaml --set scale=paper --workers 8`.
# PointMaze, AntMaze and Panda join the env axis when issues #7 and #8 land.
name: main
grid:
  env: [linear, dubins]
  method:
    grad_lite: [method=grad_lite]
    grad: [method=grad]
    cem: [method=cem]
    ctg: [encoder=goal, backbone=ctg]
    ltldog: [encoder=goal, backbone=ltldog]
    telograd: [encoder=gcn, backbone=ddpm]
    telograf: [encoder=gcn, backbone=flow]
eval:
  fixed: [split=val]
  grid: {ode_steps: [100, 10]}   # TeLoGraF at 10 steps is the paper's "Fast"
