# Why sNES, xNES and CMA-ES do not learn MuJoCo HalfCheetah under the paper protocol: the same
# three algorithms with gymnasium's control cost (charged on the action the policy asked for,
# the default), with the cost charged on the action MuJoCo applies (clipped to ±1), and under
# the standard protocol, two seeds each at 1e6 of the paper's 5e7 steps; OpenAI-ES beside them
# with either cost (docs/fidelity.md, "HalfCheetah's control cost"). Regenerate docs/control_cost/ with:
#   es-experiment studies/control_cost.yaml --parallel 1 --evaluators 2
#   es-report studies/control_cost --out docs/control_cost
name: control_cost
description: sNES, xNES, CMA-ES, OpenAI-ES on MuJoCo HalfCheetah — control cost on the asked or the applied action, paper and standard protocol
problems:
  halfcheetah: {params: params/halfcheetah.yaml, overrides: {total_steps: 1000000}}
algorithms: [snes, xnes, cma_es, openai_es]
variants:  # base: the paper protocol with gymnasium's cost (params/halfcheetah.yaml as it is)
  base: {}
  clipped: {task_options: "{control_cost: clipped}"}
  textbook: {protocol: standard}
seeds: 2
exclude:  # OpenAI-ES learns under the paper protocol: only its two costs are compared
  - {algorithm: openai_es, variant: textbook}
