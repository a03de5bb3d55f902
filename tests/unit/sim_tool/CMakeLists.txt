# stage_sim's run logic: scenarios, routes, lockstep determinism, the shipped
# scenario files (tools/stage_sim).
if(NOT TARGET stage::sim_run)
  return()
endif()
stage_add_test(sim_tool_test
  SOURCES scenario_test.cpp route_builder_test.cpp lockstep_test.cpp terrain_frame_test.cpp
  LIBS stage::sim_run
  LABELS unit
  TIMEOUT 600)
