# End-to-end tests of the stage_planner binary with its components: the real
# capture replayed by stage_pcap into stage_planner's lidar_rx over loopback,
# the controller link and the route mission against a base played by the
# test on the UDP CAN tunnel.

# Route mission (docs/mission.md): --route, --set, --stats-out; the JSON is checked
# with nlohmann-json.
find_package(nlohmann_json QUIET)
if(TARGET nlohmann_json::nlohmann_json)
  stage_add_test(stage_planner_route_mission_test SOURCES route_mission_test.cpp
                 LIBS stage::core stage::fw nlohmann_json::nlohmann_json
                 LABELS integration RESOURCE_LOCK sim_profile_ports TIMEOUT 120)
  add_dependencies(stage_planner_route_mission_test stage_planner)
  target_include_directories(stage_planner_route_mission_test PRIVATE
    ${CMAKE_CURRENT_SOURCE_DIR}/../app ${CMAKE_CURRENT_SOURCE_DIR}/../../unit/app)
else()
  message(STATUS "stage_planner_route_mission_test skipped: nlohmann-json3-dev not found")
endif()

# Safe stops (docs/control.md "Stops"): SIGTERM ramp, e-stop hold and
# recovery under both reset policies, against the base firmware simulator.
if(TARGET stage::sim)
  stage_add_test(stage_planner_safe_stop_test SOURCES safe_stop_test.cpp
                 LIBS stage::core stage::fw stage::sim LABELS integration RESOURCE_LOCK sim_profile_ports TIMEOUT 180)
  add_dependencies(stage_planner_safe_stop_test stage_planner)
  target_include_directories(stage_planner_safe_stop_test PRIVATE
    ${CMAKE_CURRENT_SOURCE_DIR}/../app ${CMAKE_CURRENT_SOURCE_DIR}/../../unit/app)
endif()

if(NOT TARGET stage_pcap)
  return()
endif()
stage_add_test(stage_planner_lidar_replay_test SOURCES lidar_replay_test.cpp
               LIBS stage::core LABELS integration RESOURCE_LOCK sim_profile_ports TIMEOUT 120)
add_dependencies(stage_planner_lidar_replay_test stage_planner stage_pcap)
target_include_directories(stage_planner_lidar_replay_test PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/../app ${CMAKE_CURRENT_SOURCE_DIR}/../../unit/app)

stage_add_test(stage_planner_controller_link_test SOURCES controller_link_test.cpp
               LIBS stage::core stage::fw LABELS integration RESOURCE_LOCK sim_profile_ports TIMEOUT 120)
add_dependencies(stage_planner_controller_link_test stage_planner)
target_include_directories(stage_planner_controller_link_test PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/../app ${CMAKE_CURRENT_SOURCE_DIR}/../../unit/app)
