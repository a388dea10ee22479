"""The robot maths: robot model, IK, collision world, trajectories, skeleton solver.

Pure and synchronous: no I/O beyond reading model files, no knowledge of graphs.
"""
