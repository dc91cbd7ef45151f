# mujoco/Walker2d — the paper's Table 4 row "Walker2D".
# MuJoCo Walker2d-v5 on gym's Walker2d-v2 asset (task option model: v2, the right foot's friction
# 0.9 as the paper ran it; v5's asset has 1.9): task_options:='{}' is Gymnasium's v5.
# protocol: paper runs what the authors' code did where it differs from the textbook
# (protocol:=standard for the textbook; es_optimizer/run/protocol.py and docs/fidelity.md list
# every difference). popsize is left to Table 4: 40 (500 for the humanoids) for OpenAI-ES, and
# under protocol paper half of it for CMA-ES, xNES and sNES, as the authors' code ran them
# (setEvoVars: batchSize = sampleSize); popsize:=40 gives the paper text's number.
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/walker2d.yaml total_steps:=1000000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
/**/optimizer:  # any namespace: -r __ns:=/name keeps this file
  ros__parameters:
    task: mujoco/Walker2d
    algorithm: openai_es
    protocol: paper
    total_steps: 50000000
    episodes: 1
    max_steps: 1000
    policy: "{type: feedforward, hidden: [50], output: linear, init: normc}"
    normalise: true
    action_noise: 0.01
    seed: 1
    task_options: "{model: v2}"
