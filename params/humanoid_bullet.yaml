# pybullet/Humanoid — the paper's Table 4 row "BulletHumanoid".
# Table 4 prints 10 x 10^8 steps; Table 3 and section 5 say 1 x 10^8, which we use. 3 episodes.
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/humanoid_bullet.yaml total_steps:=2000000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
optimizer:
  ros__parameters:
    task: pybullet/Humanoid
    algorithm: openai_es
    popsize: 500
    total_steps: 100000000
    episodes: 3
    max_steps: 1000
    policy: "{type: feedforward, hidden: [256, 256], output: linear, init: normc}"
    normalise: true
    action_noise: 0.01
    seed: 1
    task_options: "{reward: es}"
