# stage_sim scenario (docs/simulator.md "Scenarios"): scale, exploring. A
# legged robot in the procedural tunnel network of tunnel_network_large.yaml
# (stage_world generate --type tunnel_network --seed 3, at least 1 km of
# passages), exploring on its own (no route: the explore mission,
# docs/local_exploration.md and docs/global_planning.md) until every frontier
# is explored and it is home, or the time limit. A long run: about an hour of
# mission; lockstep runs it faster than real time.
scenario:
  name: tunnel_network_large_explore
  robot: legged
  planner_config: planner.yaml
  seed: 1
  time_limit_s: 3600

world:
  generate: {type: tunnel_network, seed: 3, resolution_m: 0.2, length_m: 1100}

lidar:
  rpm: 600
  range_noise_sigma_m: 0.01
  dropout_probability: 0.01

robot_model: {radius_m: 0.3, body_height_m: 0.6, step_height_m: 0.25}
