"""The robot: arms (MJCF + pinocchio), scene composition and the Cartesian-velocity
controller (config and workspace boxes, the mink IK step, servo / computed-torque actuation,
the obstacle-avoidance limit). Imports nothing from the layers above (tasks, teaching,
outputs).
"""
