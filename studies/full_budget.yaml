# Table 1's HalfCheetah row at the paper's full budget: CMA-ES, xNES, sNES and OpenAI-ES on
# MuJoCo HalfCheetah, 5e7 env-steps a run, `protocol: paper`, five runs per algorithm (5 against
# 5 is the smallest design in which a difference corrected over the row's three comparisons can
# reach p < 0.05), each with params/halfcheetah.yaml as it is (base: gymnasium's control cost
# on the action the policy asked for, as the authors' code and gym's HalfCheetah-v2 charge it)
# and with the cost on the action MuJoCo applies (clipped: the cost under which sNES, xNES and
# CMA-ES learn this task at all; docs/fidelity.md, "HalfCheetah's control cost"). One run is
# half an hour to an hour of this project's 2-core development machine; the study resumes
# exactly where it was interrupted, so it can be run in several sittings:
#   es-experiment studies/full_budget.yaml --parallel 1 --evaluators 2
# and reported with: es-report studies/full_budget --out docs/replication/full_budget
name: full_budget
description: Table 1, HalfCheetah row, at the paper's 5e7 steps — five runs per algorithm and control cost
problems:
  halfcheetah: params/halfcheetah.yaml
algorithms: [openai_es, snes, cma_es, xnes]
variants:
  base: {}
  clipped: {task_options: "{control_cost: clipped}"}
seeds: 5
