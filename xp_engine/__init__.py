"""xp_engine: Extreme-Parkour training for the Unitree A1 on NVIDIA Newton physics and Warp kernels.

Importing the package is light: Newton, rsl-rl and pxr are imported only by the modules that need them.
Conventions (frames, quaternion order, joint order, grid index order) are in ``docs/conventions.md``.
"""

__version__ = "0.1.0"
