if(NOT TARGET stage::map)
  return()
endif()
# Side-by-side scan integration (stock OcTree::insertPointCloud vs the local
# grid), frontier-update latency at two map sizes, gain and collision queries.
stage_add_benchmark(map_bench
  SOURCES map_bench.cpp
  LIBS stage::map
  ARGS "--benchmark_filter=BM_(Integrate|Gain|SegmentFree).*/0.2/tunnel")
target_include_directories(map_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# Per-point deskew of a 30k-point sweep with the pose history, next to the
# per-point-lookup baseline (docs/perf/deskew.md).
stage_add_benchmark(deskew_bench
  SOURCES deskew_bench.cpp
  LIBS stage::map)
target_include_directories(deskew_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
