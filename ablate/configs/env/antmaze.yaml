# AntMaze: gymnasium-robotics AntMaze_Large-v5 (27-dim obs), horizon 512, stored state the torso
# xy in cell units (metres / 4), control the 8 joint actions. Needs pip install -e ".[maze]".
name: antmaze
