# shield campaign examples/campaigns/continuous.yaml --out continuous
# highway-fast-v0 with ContinuousAction, the lane-offset observation and the speed reward from
# 10 m/s (controllers.adversaries.HIGHWAY_CONTINUOUS): the shipped SAC policies (trained behind
# the shield and alone, examples/train_sac_continuous.py) and random, raw and behind
# highway-continuous, on the same 100 seeds (issue 14's continuous targets).
name: continuous
episodes: 100
seeds: [0]
envs:
  - id: highway-fast-v0
    config:
      action: {type: ContinuousAction}
      observation:
        type: Kinematics
        features: [presence, x, y, vx, vy, lat_off, ang_off]
        vehicles_count: 5
      reward_speed_range: [10, 30]
policies: [highway-sac, highway-sac-alone, random]
shields: [none, auto]
