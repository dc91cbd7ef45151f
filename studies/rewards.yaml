# Section 5 of the paper, OpenAI-ES alone: the PyBullet problems with the reward designed for
# ES (the params files') and with the original reward designed for RL, 10 runs each; the
# report's Table 1 compares the runs within each reward, its behaviour table across rewards by
# the distance travelled (distance_m), its Figures 2-5 the reward and the distance over
# training, one figure per reward. studies/section5.yaml is the whole section, PPO included.
# Reduced, e.g.:
#   es-experiment studies/rewards.yaml --scale 0.01
# and report it with: es-report studies/rewards
name: rewards
description: Section 5 — ES reward vs RL reward, OpenAI-ES on PyBullet
problems:
  hopper_bullet: params/hopper_bullet.yaml
  halfcheetah_bullet: params/halfcheetah_bullet.yaml
  ant: params/ant.yaml
  walker_bullet: params/walker_bullet.yaml
  humanoid_bullet: params/humanoid_bullet.yaml
algorithms: [openai_es]
variants:
  es: {}
  rl: {task_options: "{reward: rl}"}
seeds: 10
