# pybullet/Ant — the paper's Table 4 row "BulletAnt".
# PyBullet locomotion with the paper's ES reward (section 5); task_options:='{reward: rl}' gives the original RL reward.
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/ant.yaml total_steps:=500000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
optimizer:
  ros__parameters:
    task: pybullet/Ant
    algorithm: openai_es
    popsize: 40
    total_steps: 50000000
    episodes: 1
    max_steps: 1000
    policy: "{type: feedforward, hidden: [50], output: linear, init: normc}"
    normalise: true
    action_noise: 0.01
    seed: 1
    task_options: "{reward: es}"
