# Unit tests of rt_planner/explore: route files and the route mission
# (kinematic fake robot, allocation guard), and the mission with the real
# controller in the loop (lockstep, simulated time).
stage_add_test(route_test SOURCES route_test.cpp LIBS stage::explore LABELS unit)
stage_add_test(route_mission_test SOURCES route_mission_test.cpp
               LIBS stage::explore stage::alloc_guard LABELS unit)
stage_add_test(route_mission_closed_loop_test SOURCES route_mission_closed_loop_test.cpp
               LIBS stage::explore stage::control LABELS unit)
# Local exploration steps (docs/local_exploration.md).
if(TARGET stage::map AND TARGET stage::graph)
  stage_add_test(explore_local_steps_test SOURCES local_steps_test.cpp LIBS stage::explore LABELS unit)
  stage_add_test(explore_planning_space_test SOURCES planning_space_test.cpp LIBS stage::explore LABELS unit)
  stage_add_test(explore_sub_graph_test SOURCES sub_graph_test.cpp LIBS stage::explore stage::alloc_guard LABELS unit)
  target_include_directories(explore_sub_graph_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../perf/map)
  # The global graph G_G (docs/local_exploration.md, "Global graph").
  stage_add_test(explore_global_graph_test SOURCES global_graph_test.cpp
                 LIBS stage::explore stage::alloc_guard LABELS unit)
  target_include_directories(explore_global_graph_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../perf/explore)
  # Re-positioning and re-planning (docs/global_planning.md).
  stage_add_test(explore_global_steps_test SOURCES global_steps_test.cpp
                 LIBS stage::explore stage::alloc_guard LABELS unit)
  target_include_directories(explore_global_steps_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../perf/map)
endif()
