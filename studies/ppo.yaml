# Section 5 of the paper, reduced (studies/section5.yaml is the full one): OpenAI-ES against
# PPO (the authors' baselines ppo2 settings under `protocol: paper`, docs/ppo.md) on PyBullet
# Hopper and Walker2d, each with the paper's ES reward (the params files') and the original RL
# reward, three seeds each at 3e5 steps (0.6 % of the paper's 5e7; the ES budget counts
# evaluation steps, PPO's the env steps it trains on). The report gives the final-test reward
# compared within each reward (Table 1), the distance travelled compared across rewards (the
# behaviour table), and the paper's Figures 2-5 (reward and distance over training, one figure
# per reward, a panel per robot). Regenerate what docs/replication/ppo/ holds with:
#   es-experiment studies/ppo.yaml --parallel 1 --evaluators 1
#   es-report studies/ppo --out docs/replication/ppo
name: ppo
description: Section 5 reduced — OpenAI-ES vs PPO on PyBullet Hopper and Walker2d, ES reward vs RL reward
problems:
  hopper_bullet: {params: params/hopper_bullet.yaml, overrides: {total_steps: 300000}}
  walker_bullet: {params: params/walker_bullet.yaml, overrides: {total_steps: 300000}}
algorithms: [openai_es, ppo]
variants:
  es: {}
  rl: {task_options: "{reward: rl}"}
seeds: 3
