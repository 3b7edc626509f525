"""auvctl: compare AUV controllers on 3D dynamic obstacle avoidance in ocean currents."""

__version__ = "0.1.0"
