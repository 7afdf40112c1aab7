"""MuJoCo benchmark suite for LMDS on 7-DoF arms (arms, scenes, controller, tasks)."""
