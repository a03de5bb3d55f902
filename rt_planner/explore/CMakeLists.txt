# stage_explore: the STAGE mission state machine (DESIGN.md sections 2-3,
# rt_planner/explore). Its first mode is the route mission: follow a known
# list of waypoints through the controller. The steps of local exploration
# (Algorithm 1, docs/local_exploration.md) work on the world model
# (stage::map) and the sub-graph (stage::graph). Pure cores: no threads,
# sockets or clocks; depends on stage::core (config, time) and
# stage::control (the PathSegment it fills).
file(GLOB STAGE_EXPLORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(stage_explore ${STAGE_EXPLORE_SOURCES})
add_library(stage::explore ALIAS stage_explore)
target_include_directories(stage_explore PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stage_explore PUBLIC stage::core stage::control stage::map stage::graph stage::traversability Eigen3::Eigen yaml-cpp
                      PRIVATE stage::options)
