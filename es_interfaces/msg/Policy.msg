# An evolved controller: all a robot (es_evaluators controller node) needs to run it.
# Published by the optimizer on /es/best (RELIABLE, TRANSIENT_LOCAL, depth 1) when the
# post-evaluated best improves; also exported to runs/<run_id>/best_policy.yaml.

builtin_interfaces/Time stamp     # when this policy became the run's best
string run_id                     # run that evolved it
uint32 generation                 # generation it was found in
string task                       # task registry name it was evolved on
string task_options_yaml          # YAML mapping of task options
string policy_spec_yaml           # YAML mapping of the policy spec (architecture, outputs, ...)
uint32 obs_dim                    # observation length the policy expects
uint32 act_dim                    # action length it produces
float32[] genome                  # [n] the flat parameter vector
bool normalise                    # whether observations are normalised before the network
float64[] obs_mean                # [obs_dim] normaliser mean
float64[] obs_std                 # [obs_dim] normaliser std
float64[] action_low              # [act_dim] bounds of bin outputs (empty: the actions are unbounded)
float64[] action_high             # [act_dim]
float64 fitness                   # post-evaluated reward (mean over the post-evaluation episodes)
string[] behaviour_names          # [b]
float64[] behaviour               # [b] post-evaluation behaviour measures, mean over episodes
uint8[] signature                 # HMAC-SHA256 under the shared secret (docs/security.md); empty without
