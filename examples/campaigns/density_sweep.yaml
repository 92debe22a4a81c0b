# shield campaign examples/campaigns/density_sweep.yaml --out sweep [--backend ray]
# Two traffic densities x three policies x the raw policy and two shields, 20 episodes a cell.
name: density sweep
episodes: 20
seeds: [0]
envs:
  - id: highway-fast-v0
    label: density 1
    config: {vehicles_density: 1.0}
  - id: highway-fast-v0
    label: density 1.5
    config: {vehicles_density: 1.5}
policies:
  - random
  - highway-dqn
  - controllers.highway.rule_based:aggressive_driver
shields:
  - none
  - highway-discrete
  - highway-learned-instead
