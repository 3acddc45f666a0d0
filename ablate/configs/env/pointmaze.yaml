# PointMaze: gymnasium-robotics PointMaze_Large-v3, horizon 512, state (x, y, vx, vy), 2-D force
# action; specifications in cell units (side 1). Needs pip install -e ".[maze]".
name: pointmaze
