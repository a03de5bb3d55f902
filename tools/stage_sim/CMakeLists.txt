# stage_sim: runs simulator scenarios in lockstep or hardware-in-the-loop mode
# (docs/simulator.md "stage_sim"). The run logic is a library so that tests
# drive it (tests/unit/sim_tool).
if(NOT TARGET stage::sim OR NOT TARGET stage::sim_report OR NOT TARGET stage::explore
   OR NOT TARGET stage::app OR NOT TARGET stage::depth OR NOT TARGET nlohmann_json::nlohmann_json)
  message(STATUS "stage_sim: a part is missing (sim, sim_report, explore, app, depth); skipped")
  return()
endif()
add_library(stage_sim_run STATIC scenario.cpp route_builder.cpp plant.cpp run_common.cpp
            lockstep.cpp hil.cpp)
add_library(stage::sim_run ALIAS stage_sim_run)
target_include_directories(stage_sim_run PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(stage_sim_run PUBLIC stage::sim stage::sim_report stage::explore stage::app
                      stage::depth nlohmann_json::nlohmann_json PRIVATE stage::options)
stage_add_executable(stage_sim SOURCES main.cpp LIBS stage::sim_run)
