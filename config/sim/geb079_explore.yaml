# stage_sim scenario (docs/simulator.md "Scenarios"): a legged robot in a real
# building, the OctoMap of building 079 (University of Freiburg, 0.08 m,
# ../shared/data/worlds/geb079.bt), exploring on its own (no route: the
# explore mission, docs/local_exploration.md) until local exploration is
# exhausted or the time limit. The map's rooms have no scanned floor, so a
# legged robot can only explore the corridor.
scenario:
  name: geb079_explore
  robot: legged
  planner_config: planner.yaml
  seed: 1
  time_limit_s: 600

world:
  file: ../../../shared/data/worlds/geb079.bt

start: {x_m: -4.0, y_m: 0.0, z_m: 0.5, yaw_deg: 0}


lidar:
  rpm: 600
  range_noise_sigma_m: 0.01
  dropout_probability: 0.01

# RealSense D455 simulator (docs/depth.md), as corridor_door.
depth:
  enabled: true
  mount: {x_m: 0.3, z_m: 0.45, pitch_deg: 20}
  camera: {width: 212, height: 120, rate_hz: 10, pixel_stride: 1}

robot_model: {radius_m: 0.3, body_height_m: 0.6, step_height_m: 0.25}

scene:
  events:
    # A rockfall in the corridor behind the robot: armed when the robot has
    # reached the corridor's far end, fired once it has walked back more than
    # 9 m from the place; the lidar still sees it down the corridor.
    - name: corridor_rockfall
      action: rockfall
      min_m: [24.0, -0.9, -0.3]
      max_m: [24.6, 0.9, 1.5]
      after_robot_in_min_m: [25.0, -1.0, -1.0]
      after_robot_in_max_m: [27.0, 1.0, 2.0]
      when_hidden: true
      hidden_distance_m: 9.0
