"""The rig and what follows from its geometry: description, kinematics, statics, workspace.

Pure functions over arrays (and one compiled per-pose kernel module, :mod:`.kernels`); no
state, no time.
"""
