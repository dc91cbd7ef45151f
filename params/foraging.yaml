# swarm/Foraging — the paper's Table 4 row "Swarm foraging".
# Ten robots share one recurrent 10-unit controller; 6 episodes; the whole paper budget is short.
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/foraging.yaml total_steps:=300000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
optimizer:
  ros__parameters:
    task: swarm/Foraging
    algorithm: openai_es
    popsize: 40
    total_steps: 1500000
    episodes: 6
    max_steps: 250
    policy: "{type: recurrent, hidden: 10, output: tanh, init: xavier}"
    normalise: false
    action_noise: 0.0
    seed: 1
