"""Environments (Linear, Dubins, PointMaze, AntMaze, Panda): arrive with issues #3, #7, #8."""
