# stage_sim scenario (docs/simulator.md "Scenarios"): an aerial robot in a
# procedural cave with junctions, narrow passages, shafts and a large cavern
# (stage_world generate --type cave --seed 1), exploring on its own (no
# route: the explore mission, docs/local_exploration.md) until local
# exploration is exhausted or the time limit.
scenario:
  name: cave_explore
  robot: aerial
  planner_config: planner_aerial.yaml
  seed: 1
  time_limit_s: 600

world:
  generate: {type: cave, seed: 1, resolution_m: 0.2}

lidar:
  rpm: 600
  range_noise_sigma_m: 0.01
  dropout_probability: 0.01

robot_model: {radius_m: 0.3}

