"""PPO (stable-baselines3) as one more algorithm of a run, ROS-free.

- :mod:`es_optimizer.ppo.options`: the options, OpenAI baselines' ppo2 settings mapped to
  stable-baselines3's arguments (no torch needed: the run configuration checks them);
- :mod:`es_optimizer.ppo.trainer`: stable-baselines3's PPO on the es_tasks Gymnasium envs,
  one update at a time, and the mean policy as an es_tasks genome + normaliser;
- :mod:`es_optimizer.ppo.run`: the run core (budget, held-out evaluation, best policy, the
  per-update statistics row), which the PPO run driver (``es_optimizer.ppo.driver``) and
  :func:`es_optimizer.ppo.run.train_here` drive.

torch and stable-baselines3 are the ``[ppo]`` extra; only the trainer imports them.
"""

from es_optimizer.ppo.options import ALGORITHM

__all__ = ["ALGORITHM"]
