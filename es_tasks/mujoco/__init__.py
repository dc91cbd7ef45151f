"""MuJoCo locomotion tasks (``mujoco/<Robot>``): gymnasium v5's definitions on raw ``mujoco``.

Import :mod:`es_tasks.mujoco.task` (or use ``es_tasks.make``) to build a task; this package
module imports nothing heavy.
"""
