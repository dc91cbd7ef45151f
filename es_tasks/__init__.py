"""es_tasks: ROS-free tasks, policy networks and observation normalisation.

``make(name, **options)`` builds a task, ``task_for(name, options)`` the one instance a
process keeps for it, ``names()`` lists the registered ones. Every task
evaluates a *batch* of genomes (see :class:`es_tasks.base.Task`). Nothing here imports ROS.
"""

from es_tasks.base import EvalConditions, Normaliser
from es_tasks.registry import family_of, make, names, register, task_for

__all__ = ["EvalConditions", "Normaliser", "family_of", "make", "names", "register", "task_for"]

# Task families register here as they land (module imported only on first make()).
register("cartpole/LongDoublePole", "es_tasks.cartpole.double_pole:make")
register("mujoco/Swimmer", "es_tasks.mujoco.task:make_swimmer")
register("mujoco/Hopper", "es_tasks.mujoco.task:make_hopper")
register("mujoco/HalfCheetah", "es_tasks.mujoco.task:make_half_cheetah")
register("mujoco/Walker2d", "es_tasks.mujoco.task:make_walker2d")
register("mujoco/Ant", "es_tasks.mujoco.task:make_ant")
register("mujoco/Humanoid", "es_tasks.mujoco.task:make_humanoid")
register("pybullet/Hopper", "es_tasks.pybullet.task:make_hopper")
register("pybullet/HalfCheetah", "es_tasks.pybullet.task:make_half_cheetah")
register("pybullet/Ant", "es_tasks.pybullet.task:make_ant")
register("pybullet/Walker2d", "es_tasks.pybullet.task:make_walker2d")
register("pybullet/Humanoid", "es_tasks.pybullet.task:make_humanoid")
register("swarm/Foraging", "es_tasks.swarm.foraging:make")
# Load generators for benchmarking the optimizer (they sleep instead of simulating):
register("load/Humanoid", "es_tasks.load:make_humanoid")
register("load/DoublePole", "es_tasks.load:make_double_pole")
