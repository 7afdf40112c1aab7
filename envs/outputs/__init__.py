"""Outputs: result files, the markdown report and the rerun recordings. Uses the layers
below (robot, tasks, teaching); nothing below imports it.
"""
