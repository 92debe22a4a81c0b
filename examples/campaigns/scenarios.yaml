# shield campaign examples/campaigns/scenarios.yaml --out scenarios [--backend ray]
# highway-env's scenarios with the full meta-action set, raw and behind the automatic preset:
# random, always-FASTER, overtaking and aggressive policies, 20 episodes a cell (issue 14).
# intersection-v0 has longitudinal actions only: examples/campaigns/intersection.yaml.
name: scenarios
episodes: 20
seeds: [0]
envs: [highway-fast-v0, merge-v0, exit-v0, two-way-v0, roundabout-v0]
policies:
  - random
  - controllers.adversaries:always_faster
  - controllers.adversaries:overtaker
  - controllers.highway.rule_based:aggressive_driver
shields: [none, auto]
