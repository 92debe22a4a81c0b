# shield campaign examples/campaigns/intersection.yaml --out intersection
# intersection-v0 (SLOWER/IDLE/FASTER only), raw and behind the automatic preset, 20 episodes a cell.
name: intersection
episodes: 20
seeds: [0]
envs: [intersection-v0]
policies: [random, controllers.adversaries:rushing_through]
shields: [none, auto]
