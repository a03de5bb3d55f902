# stage_sim's run logic: scenarios, routes, lockstep determinism, the shipped
# scenario files, the run recorder (tools/stage_sim; OpenCV reads its
# pictures back).
if(NOT TARGET stage::sim_run)
  return()
endif()
stage_add_test(sim_tool_test
  SOURCES scenario_test.cpp route_builder_test.cpp lockstep_test.cpp terrain_frame_test.cpp
          recorder_test.cpp
  LIBS stage::sim_run opencv_core opencv_imgcodecs
  LABELS unit
  TIMEOUT 600)
