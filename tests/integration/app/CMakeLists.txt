# Integration tests of stage_planner: the real binary as a child process
# (notify socket bound by the test, signals, exit codes) and the in-process
# App with a stalling component. Loopback/AF_UNIX only.
# RESOURCE_LOCK: config/sim/planner.yaml binds fixed loopback ports.
stage_add_test(stage_planner_process_test SOURCES stage_planner_process_test.cpp
               LIBS stage::core LABELS integration RESOURCE_LOCK sim_profile_ports)
add_dependencies(stage_planner_process_test stage_planner)
target_compile_definitions(stage_planner_process_test PRIVATE
  STAGE_PROJECT_VERSION="${PROJECT_VERSION}")
target_include_directories(stage_planner_process_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../unit/app)

stage_add_test(app_watchdog_test SOURCES app_watchdog_test.cpp LIBS stage::app LABELS integration)
target_include_directories(app_watchdog_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../unit/app)

# stage_planner's threads as add_components assembles them, in-process on
# loopback (lidar_rx on the profile's ports): the allocation guard on lidar_rx, fw_rx and the
# controller, and an exception out of a thread (docs/control.md, "Stops").
if(TARGET stage::sim AND TARGET stage::alloc_guard)
  stage_add_test(app_assembled_threads_test SOURCES assembled_threads_test.cpp
                 LIBS stage::app stage::sim stage::alloc_guard LABELS integration
                 RESOURCE_LOCK sim_profile_ports TIMEOUT 180)
  target_include_directories(app_assembled_threads_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../unit/app)
endif()
