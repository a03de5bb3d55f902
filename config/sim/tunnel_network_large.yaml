# stage_sim scenario (docs/simulator.md "Scenarios"): scale. A legged robot
# in a procedural tunnel network of at least 1 km of passages (stage_world
# generate --type tunnel_network --seed 3 with length_m 1100), walking a
# depth-first tour of 400 m of it.
scenario:
  name: tunnel_network_large
  robot: legged
  planner_config: planner.yaml
  seed: 1
  time_limit_s: 900

world:
  generate: {type: tunnel_network, seed: 3, resolution_m: 0.2, length_m: 1100}

route:
  goal_tolerance_m: 0.8
  auto: {length_m: 400, spacing_m: 2.0}

lidar:
  rpm: 600
  range_noise_sigma_m: 0.01
  dropout_probability: 0.01

robot_model: {radius_m: 0.3, body_height_m: 0.6, step_height_m: 0.25}
