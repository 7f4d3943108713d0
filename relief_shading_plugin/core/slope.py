"""Horn's (1981) slope kernels: gradients of elevation per cell, east and north (rows run south).

One definition for the analytic Lambert model and the network's fixed slope features.
"""
import numpy as np

HORN_EAST = np.array([[-1, 0, 1], [-2, 0, 2], [-1, 0, 1]], np.float32) / 8
HORN_NORTH = np.array([[1, 2, 1], [0, 0, 0], [-1, -2, -1]], np.float32) / 8
