# mujoco/Humanoid — the paper's Table 4 row "Humanoid".
# MuJoCo Humanoid-v5; CMA-ES and xNES do not scale to its ~167k parameters (the paper: n/a).
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/humanoid.yaml total_steps:=2000000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
optimizer:
  ros__parameters:
    task: mujoco/Humanoid
    algorithm: openai_es
    popsize: 500
    total_steps: 250000000
    episodes: 1
    max_steps: 1000
    policy: "{type: feedforward, hidden: [256, 256], output: linear, init: normc}"
    normalise: true
    action_noise: 0.01
    seed: 1
