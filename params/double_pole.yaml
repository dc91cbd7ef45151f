# cartpole/LongDoublePole — the paper's Table 4 row "Long double-pole".
# Recurrent 3-10-1 net, 50 episodes, no normalisation, no action noise; 500 post-evaluation episodes as the authors' ErDpole.ini.
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/double_pole.yaml total_steps:=50000000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
optimizer:
  ros__parameters:
    task: cartpole/LongDoublePole
    algorithm: openai_es
    popsize: 40
    total_steps: 10000000000
    episodes: 50
    max_steps: 1000
    policy: "{type: recurrent, hidden: 10, output: tanh, init: xavier}"
    normalise: false
    action_noise: 0.0
    seed: 1
    post_eval_episodes: 500
