# pybullet/Humanoid — the paper's Table 4 row "BulletHumanoid".
# Table 4 prints 10 x 10^8 steps; Table 3 and section 5 say 1 x 10^8, which we use. 3 episodes.
# ES reward: the authors' six-part function (evorobotpy2 f7e008b), es_variant: table3, with the
# heading cost squared as their code has it; es_variant: text reads the paper literally.
# Network and episodes are the paper's (2 x 256 tanh, 3 episodes: 81,681 parameters);
# evorobotpy's xhumanoid/humanoid.ini has 1 x 64 on 1 episode (3,985), whose ten committed runs
# post-evaluate at 931 +- 736, not Table 3's 1867 +- 308 (docs/fidelity.md, row 16). The .ini's
# network: policy:='{hidden: [64]}' episodes:=1
# protocol: paper runs what the authors' code did where it differs from the textbook
# (protocol:=standard for the textbook; es_optimizer/run/protocol.py and docs/fidelity.md list
# every difference). popsize is left to Table 4: 40 (500 for the humanoids) for OpenAI-ES, and
# under protocol paper half of it for CMA-ES, xNES and sNES, as the authors' code ran them
# (setEvoVars: batchSize = sampleSize); popsize:=40 gives the paper text's number.
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/humanoid_bullet.yaml total_steps:=2000000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
/**/optimizer:  # any namespace: -r __ns:=/name keeps this file
  ros__parameters:
    task: pybullet/Humanoid
    algorithm: openai_es
    protocol: paper
    total_steps: 100000000
    episodes: 3
    max_steps: 1000
    policy: "{type: feedforward, hidden: [256, 256], output: linear, init: normc}"
    normalise: true
    action_noise: 0.01
    seed: 1
    task_options: "{reward: es, es_variant: table3}"
