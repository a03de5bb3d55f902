# One UpdateGlobalGraph into a global graph G_G of 1k, 20k and 100k nodes
# (docs/local_exploration.md, "Global graph"; docs/perf/global_graph.md).
if(TARGET stage::explore)
  stage_add_benchmark(explore_global_graph_bench
    SOURCES global_graph_bench.cpp
    LIBS stage::explore)
endif()
if(NOT TARGET stage::explore OR NOT TARGET stage::sim)
  return()
endif()
# Per-step latency of local exploration (docs/local_exploration.md) on a map
# built from a generated tunnel network (stage_world generator, seed 1).
stage_add_benchmark(explore_local_bench
  SOURCES local_bench.cpp
  LIBS stage::explore stage::sim)
target_include_directories(explore_local_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../map)
# Whole LocalExplorer iterations on map checkpoints recorded from the explore
# scenarios (tests/data/explore/README.md), with each run's planner profile.
if(TARGET stage::app)
  stage_add_benchmark(explore_checkpoint_bench
    SOURCES checkpoint_bench.cpp
    LIBS stage::app stage::explore)
endif()
