# The reduced Table 3 committed in docs/replication/table3/: OpenAI-ES on PyBullet Hopper with
# the paper's setting, without weight decay, without observation normalisation, and with
# populations of 100, 200 and 500 at the same total steps (the standard is popsize 40; the
# paper's Table 3), three seeds each at 2e5 of the paper's 5e7 steps (18 runs, about 20 minutes
# on one core). Regenerate it with:
#   es-experiment studies/replication_ablation.yaml --parallel 1 --evaluators 1
#   es-report studies/replication_ablation --out docs/replication/table3
name: replication_ablation
description: reduced Table 3 (PyBullet Hopper, OpenAI-ES)
problems:
  hopper_bullet: {params: params/hopper_bullet.yaml, overrides: {total_steps: 200000}}
algorithms: [openai_es]
variants:
  standard: {}
  no_weight_decay: {algorithm_options: "{weight_decay: 0.0}"}
  no_normalisation: {normalise: false}
  popsize_100: {popsize: 100}
  popsize_200: {popsize: 200}
  popsize_500: {popsize: 500}
seeds: 3
