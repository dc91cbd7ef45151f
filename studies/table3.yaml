# The paper's Table 3: OpenAI-ES on the PyBullet problems with the ES reward, 10 runs per
# setting: the standard setting, without weight decay and without observation normalisation
# (the ablations), and with populations of 40, 100, 200 and 500 at the same total number of
# evaluation steps (5e7, HumanoidBullet 1e8: Table 3's caption). The standard setting *is*
# popsize 40 (HumanoidBullet: 500), so that popsize row is not run twice: `exclude` drops it
# and es-report shows the standard runs in it, as the paper repeats the standard's numbers.
# es-report prints the paper's layout (a row per setting, a column per problem, the paper's
# value beside each cell), tests each setting against the standard in two Bonferroni
# families per problem (the two ablations; the population sizes run apart from the standard)
# and marks a setting only where it is significantly lower. Reduced, e.g. a hundredth of
# every budget:
#   es-experiment studies/table3.yaml --scale 0.01
# and report it with: es-report studies/table3
name: table3
description: Table 3 — OpenAI-ES on PyBullet; standard / no weight decay / no normalisation / popsize 40-500
problems:
  hopper_bullet: params/hopper_bullet.yaml
  halfcheetah_bullet: params/halfcheetah_bullet.yaml
  ant: params/ant.yaml
  walker_bullet: params/walker_bullet.yaml
  humanoid_bullet: params/humanoid_bullet.yaml
algorithms: [openai_es]
variants:
  standard: {}
  no_weight_decay: {algorithm_options: "{weight_decay: 0.0}"}
  no_normalisation: {normalise: false}
  popsize_40: {popsize: 40}
  popsize_100: {popsize: 100}
  popsize_200: {popsize: 200}
  popsize_500: {popsize: 500}
exclude:  # the standard's own population size: the standard runs stand for it
  - {problem: hopper_bullet, variant: popsize_40}
  - {problem: halfcheetah_bullet, variant: popsize_40}
  - {problem: ant, variant: popsize_40}
  - {problem: walker_bullet, variant: popsize_40}
  - {problem: humanoid_bullet, variant: popsize_500}
seeds: 10
