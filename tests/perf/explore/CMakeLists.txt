if(NOT TARGET stage::explore OR NOT TARGET stage::sim)
  return()
endif()
# Per-step latency of local exploration (docs/local_exploration.md) on a map
# built from a generated tunnel network (stage_world generator, seed 1).
stage_add_benchmark(explore_local_bench
  SOURCES local_bench.cpp
  LIBS stage::explore stage::sim)
target_include_directories(explore_local_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../map)
