"""PyBullet locomotion tasks (``pybullet/<Robot>``) with the original and the ES rewards.

Import :mod:`es_tasks.pybullet.task` (or use ``es_tasks.make``) to build a task; this package
module imports nothing heavy.
"""
