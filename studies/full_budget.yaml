# Table 1's HalfCheetah row at the paper's full budget: CMA-ES, xNES, sNES and OpenAI-ES on
# MuJoCo HalfCheetah, 5e7 env-steps a run, `protocol: paper`, params/halfcheetah.yaml as it is,
# five runs per algorithm (5 against 5 is the smallest design in which a difference corrected
# over the row's three comparisons can reach p < 0.05). One run is about half an hour of this
# project's 2-core development machine; the study resumes exactly where it was interrupted, so
# it can be run in several sittings:
#   es-experiment studies/full_budget.yaml --parallel 1 --evaluators 2
# and reported with: es-report studies/full_budget --out docs/replication/full_budget
name: full_budget
description: Table 1, HalfCheetah row, at the paper's 5e7 steps — five runs per algorithm
problems:
  halfcheetah: params/halfcheetah.yaml
algorithms: [openai_es, snes, cma_es, xnes]
seeds: 5
