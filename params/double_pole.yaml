# cartpole/LongDoublePole — the paper's Table 4 row "Long double-pole".
# Recurrent 3-10-1 net, 50 episodes, no normalisation, no action noise; 500 post-evaluation episodes as the authors' ErDpole.ini.
# Under protocol paper this file runs the authors' EME simulator (variant: eme), which produced
# Table 1: its force is F = 20 (a - 0.5) N for a tanh output a, i.e. ASYMMETRIC, -30..+10 N, and
# its poles are 0.1/0.05 kg. task_options:='{variant: evorobotpy}' is the symmetric F = 10 a.
# protocol: paper runs what the authors' code did where it differs from the textbook
# (protocol:=standard for the textbook; es_optimizer/run/protocol.py and docs/fidelity.md list
# every difference). popsize is left to Table 4: 40 (500 for the humanoids) for OpenAI-ES, and
# under protocol paper half of it for CMA-ES, xNES and sNES, as the authors' code ran them
# (setEvoVars: batchSize = sampleSize); popsize:=40 gives the paper text's number.
# pipeline_depth 3: generation g's 500-episode post-evaluation runs beside g+1's candidates,
# with the same results (docs/speed.md); generations here are short, and waiting for it cost a
# third of the run's time on two evaluators.
# Shorten a run for a demo with overrides, e.g.:
#   es-evolve params/double_pole.yaml total_steps:=50000000
# Any other parameter (algorithm, popsize, seed, ...) is overridden the same way; see
# es_optimizer/run/config.py for all of them and their meaning.
/**/optimizer:  # any namespace: -r __ns:=/name keeps this file
  ros__parameters:
    task: cartpole/LongDoublePole
    algorithm: openai_es
    protocol: paper
    total_steps: 10000000000
    episodes: 50
    max_steps: 1000
    policy: "{type: recurrent, hidden: 10, output: tanh, init: xavier}"
    normalise: false
    action_noise: 0.0
    seed: 1
    post_eval_episodes: 500
    task_options: "{variant: eme}"
    pipeline_depth: 3
