# The paper's section 5 (Figures 2-5): OpenAI-ES and PPO on the five PyBullet robots, each
# with the reward designed for evolution strategies (the params files' "es" reward) and the
# original reward designed for reinforcement learning ("rl"), 10 runs per cell, 5e7 steps a
# run for every robot, the HumanoidBullet included: section 5 says "the evolutionary or
# learning process is continued for 5e7 steps" right after describing the HumanoidBullet's
# network, and Figures 2-5 show the five robots side by side; the 1e8 of Table 3's caption is
# that table's budget (studies/table3.yaml) and Table 4's 10e8 matches neither
# (docs/replication/README.md). OpenAI-ES counts the steps of its evaluation episodes, PPO the
# env steps it trains on. Every run is its params file's `protocol: paper` run (PPO: the
# authors' baselines ppo2 settings, docs/ppo.md). es-report draws Figure 2 (reward, RL reward),
# 3 (distance, RL reward), 4 and 5 (the same with the ES reward), a panel per robot, and
# compares rewards within a reward and across rewards by the distance travelled. At the full
# budget this is thousands of CPU-hours; run it reduced, e.g. a hundredth of the budget:
#   es-experiment studies/section5.yaml --scale 0.01
# and report it with: es-report studies/section5
name: section5
description: Section 5 — OpenAI-ES vs PPO on the PyBullet robots, ES reward vs RL reward
problems:
  hopper_bullet: {params: params/hopper_bullet.yaml, overrides: {total_steps: 50000000}}
  halfcheetah_bullet: {params: params/halfcheetah_bullet.yaml, overrides: {total_steps: 50000000}}
  ant: {params: params/ant.yaml, overrides: {total_steps: 50000000}}
  walker_bullet: {params: params/walker_bullet.yaml, overrides: {total_steps: 50000000}}
  humanoid_bullet: {params: params/humanoid_bullet.yaml, overrides: {total_steps: 50000000}}
algorithms: [openai_es, ppo]
variants:
  es: {}
  rl: {task_options: "{reward: rl}"}
seeds: 10
