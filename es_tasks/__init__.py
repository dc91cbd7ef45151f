"""es_tasks: ROS-free tasks, policy networks and observation normalisation.

``make(name, **options)`` builds a task, ``names()`` lists the registered ones. Every task
evaluates a *batch* of genomes (see :class:`es_tasks.base.Task`). Nothing here imports ROS.
"""

from es_tasks.registry import make, names, register

__all__ = ["make", "names", "register"]

# Task families register here as they land (module imported only on first make()).
