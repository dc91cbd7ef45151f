# mujoco/Swimmer — the paper's Table 4 row "Swimmer".
# MuJoCo Swimmer-v5 model, reward and observation; 10-bin outputs.
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/swimmer.yaml total_steps:=400000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
optimizer:
  ros__parameters:
    task: mujoco/Swimmer
    algorithm: openai_es
    popsize: 40
    total_steps: 50000000
    episodes: 1
    max_steps: 1000
    policy: "{type: feedforward, hidden: [50], output: bins, bins: 10, init: normc}"
    normalise: true
    action_noise: 0.01
    seed: 1
