"""Teaching: the scripted teacher, the incremental-learning loop
(:func:`envs.teaching.loop.run_task`) and the run hooks that observe it. Uses the robot
and the tasks, never the outputs.
"""
