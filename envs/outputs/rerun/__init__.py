"""Rerun recordings of task runs and of the LASA benchmark, written headless.

Modules: :mod:`~envs.outputs.rerun.hook` (the task recording), ``geometry`` (scene geoms,
body transforms, labels: one per text and per place), ``series`` (time series),
``field`` (the learned field), ``framing`` (the 3-D views' camera from the task's
geometry), ``blueprint`` (layouts), ``lasa`` (the LASA recording), ``recording`` (the
atomic file, colours).

:class:`RerunHook` implements :class:`envs.teaching.hooks.RunHook`: the task runner calls it and it
writes a ``.rrd`` file that ``rerun file.rrd`` opens on a ready-made layout.
:func:`log_lasa` records the LASA benchmark in 2-D the same way. Neither ever spawns a
viewer; both write to a temporary file next to the target and rename it when done, so
a reader never sees a half-written recording and a failed run leaves none behind.

Entity paths of a task recording (all positions in the world frame, SI units)::

    world                                   view coordinates (right-handed, z up)
    world/scene/<geom>                      static geoms of the world body (table, obstacles,
                                            surface), static
    world/<body path>                       one entity per body with geoms (``arm/link3`` ->
                                            ``world/arm/link3``): Transform3D, static for bodies
                                            welded to the world, else every k-th control step
    world/<body path>/<geom>                the body's capsules, cylinders, boxes, spheres,
                                            ellipsoids in the body frame, static
    world/targets/<site>                    target sites (spheres), static
    world/task/<key>                        task geometry from ``info`` (e.g. a pattern), static
    world/ee                                end-effector point, every k-th step
    world/contact_force                     polish-v2: the contact force as an arrow, every
                                            k-th step
    world/perturbation/force                a perturbation's external force: an arrow ending
                                            at the end effector, 1 mm per N, while it acts
    world/perturbation/target               the target after a jump (perturbed episodes)
    world/paths/<phase>/episode_NNNN        end-effector path of an episode, one strip per
                                            stretch, blue where LMDS drove, orange where the
                                            teacher did
    world/interventions/episode_NNNN        the teacher's stretches alone (thick)
    world/field/slice                       outline of the slice the field is drawn on
    world/field/arrows                      DS velocity g(x) on the slice, coloured by kappa
                                            (grey where M = I)
    world/field/streamlines                 a few streamlines of g
    world/field/gp_points/kappa             GP training inputs coloured by their kappa target
    world/field/gp_points/rotation          the same coloured by their rotation angle |theta|
    world/field/locality/boundary           where the distance to the nearest training input
                                            equals ``locality_radius`` on the slice (M = I
                                            outside)
    world/field/locality/spheres            spheres of radius ``locality_radius`` around (up
                                            to ``max_spheres``) training inputs
    world/field/attractor                   the attractor x*
    plots/speed/{commanded,achieved,lmds}   |v| [m/s]
    plots/velocity/{commanded,achieved}     v (x, y, z) [m/s]
    plots/tracking_error                    |achieved - commanded| / |commanded|
    plots/modulation/{kappa,rotation_angle} GP-MDS kappa and |theta| [rad] at the end effector
    plots/teacher_active                    1 while the teacher drives
    plots/points_kept                       GP-MDS training points, at each learning update
    plots/force/{normal,target,band_low,band_high}
                                            polish-v2: normal contact force, its target and
                                            band [N]
    episodes/<metric>                       per episode: success, points_kept, corrections,
                                            tracking_error_mean/max, teacher_fraction and every
                                            other number of the episode summary
    log/teacher                             text log: each intervention (start, end, length)
    log/run                                 text log: run start, episode summaries, run end
    run/info, run/result                    the run's config and result as JSON documents

Timelines: ``sim_time`` (simulation time accumulated over the run's episodes, so episodes
follow each other), ``episode`` and ``step`` (control step index over the run).
"""

from envs.outputs.rerun.hook import RerunHook
from envs.outputs.rerun.lasa import log_lasa
from envs.outputs.rerun.recording import APPLICATION_ID, LMDS_COLOR, TEACHER_COLOR

__all__ = ["APPLICATION_ID", "LMDS_COLOR", "TEACHER_COLOR", "RerunHook", "log_lasa"]
