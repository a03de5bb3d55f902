# stage_sim scenario (docs/simulator.md "Scenarios"): an aerial robot in a
# procedural cave with junctions, narrow passages, shafts and a large cavern
# (stage_world generate --type cave --seed 1), flying a depth-first tour of
# the cave's passages 1.2 m above the floor.
scenario:
  name: cave
  robot: aerial
  planner_config: planner_aerial.yaml
  seed: 1
  time_limit_s: 300

world:
  generate: {type: cave, seed: 1, resolution_m: 0.2}

route:
  goal_tolerance_m: 0.8
  auto: {length_m: 150, spacing_m: 2.0, height_m: 1.2}

lidar:
  rpm: 600
  range_noise_sigma_m: 0.01
  dropout_probability: 0.01

robot_model: {radius_m: 0.3}

