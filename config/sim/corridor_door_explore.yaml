# stage_sim scenario (docs/simulator.md "Scenarios"): corridor_door.yaml with
# no route and a second way: the legged robot explores a 20 m corridor, the
# room and the side corridor that loops back from the room to behind its
# start, on its own (the explore mission: docs/local_exploration.md and
# docs/global_planning.md). The door closes once the robot is in the room
# and far from the doorway; on its way back through the door the robot finds
# the segment blocked, removes the pathway from G_G, re-plans and comes home
# by the loop. `make demo` runs this scenario in hil.
#   stage_sim --scenario config/sim/corridor_door_explore.yaml --mode hil --report out/
scenario:
  name: corridor_door_explore
  robot: legged
  planner_config: planner.yaml   # stage_planner's profile (relative to this file)
  seed: 1
  time_limit_s: 480

# The door is 1.8 m wide (a double door): the planner's collision sphere (map
# robot_radius_m 0.55 m: Spot's half width and a margin) needs 1.1 m, and a
# 0.2 m voxel map leaves it three voxel columns to pass in (the route scenario
# drives through the 1 m door without the planner's checks).
world:
  generate: {type: corridor_door, seed: 1, resolution_m: 0.2, length_m: 20, door_width_m: 1.8, loop_passage: true}

# The world's sidecar start: (1.5, 0, 0) facing +x, the corridor's far end
# is the door at x = 20 m, the room spans x 20.4..27.8 m, |y| <= 3.7 m; the
# room's furniture is a box and a pillar at x 24..26.3, y -3..-1. The loop: a
# side corridor at y -3.6..-1.6 from the room's west wall to x = -2 m, and a
# connector there up to the main corridor's west end behind the start. The
# corridor is 20 m (the route scenario's is 30 m) so that the exploration,
# which walks it four times, fits the demo's minutes.

lidar:
  rpm: 600
  range_noise_sigma_m: 0.01
  dropout_probability: 0.01

# RealSense D455 simulator (docs/depth.md): frames over UDP to 127.0.0.1:9750
# classified by stage_planner's depth thread (hil) or the same step in lockstep
# (docs/simulator.md "Depth and terrain").
depth:
  enabled: true
  mount: {x_m: 0.3, z_m: 0.45, pitch_deg: 20}
  camera: {width: 212, height: 120, rate_hz: 10, pixel_stride: 1}
  class_images_at_s: [3, 20]

robot_model: {radius_m: 0.3, body_height_m: 0.6, step_height_m: 0.25}

base:
  initial_mode: autonomous

scene:
  events:
    # Armed once the robot is inside the room (past the doorway), then fired
    # when it is more than 5 m from the door: the door closes behind it.
    - name: door_closes
      action: close_region
      region: door
      after_robot_in_min_m: [21.0, -3.7, -1.0]
      after_robot_in_max_m: [27.8, 3.7, 3.0]
      when_hidden: true
      hidden_distance_m: 5.0
