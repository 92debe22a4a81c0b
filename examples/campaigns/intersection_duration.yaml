# shield campaign examples/campaigns/intersection_duration.yaml --out intersection-duration
# Why intersection-v0's shielded arrival falls short of raw (README, the scenario table): the
# rushing policy raw and behind the automatic preset on the same 30 seeds, in the default
# 13-second episode, lengthened to 20 and 30 seconds, and with no vehicle at reset (only the
# challenger and the vehicles spawned on the way).
name: intersection duration
episodes: 30
seeds: [0]
envs:
  - intersection-v0
  - id: intersection-v0
    label: 20 s
    config: {duration: 20}
  - id: intersection-v0
    label: 30 s
    config: {duration: 30}
  - id: intersection-v0
    label: empty at reset
    config: {initial_vehicle_count: 0}
policies: [controllers.adversaries:rushing_through]
shields: [none, auto]
