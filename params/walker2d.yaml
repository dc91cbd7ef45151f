# mujoco/Walker2d — the paper's Table 4 row "Walker2D".
# MuJoCo Walker2d-v5.
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/walker2d.yaml total_steps:=1000000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
optimizer:
  ros__parameters:
    task: mujoco/Walker2d
    algorithm: openai_es
    popsize: 40
    total_steps: 50000000
    episodes: 1
    max_steps: 1000
    policy: "{type: feedforward, hidden: [50], output: linear, init: normc}"
    normalise: true
    action_noise: 0.01
    seed: 1
