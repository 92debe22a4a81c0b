# shield campaign examples/campaigns/continuous.yaml --out continuous
# highway-fast-v0 with ContinuousAction: the shipped SAC policies (trained behind the shield and
# alone, examples/train_sac_continuous.py) and random, raw and behind highway-continuous, on the
# same 100 seeds (issue 14's continuous targets).
name: continuous
episodes: 100
seeds: [0]
envs:
  - id: highway-fast-v0
    config: {action: {type: ContinuousAction}}
policies: [highway-sac, highway-sac-alone, random]
shields: [none, auto]
