# DijkstraPathsToFrontierNodes on a 1500-node sub-graph and
# NearestNeighboursLookup (kd-tree build + 1500 queries on 20k points), each
# next to a plain baseline (docs/graph.md "Benchmarks").
if(NOT TARGET stage::graph)
  return()
endif()
set(_graph_bench_libs stage::graph stage::core)
if(TARGET stage::alloc_guard)
  list(APPEND _graph_bench_libs stage::alloc_guard)
endif()
stage_add_benchmark(graph_bench
  SOURCES graph_bench.cpp
  LIBS ${_graph_bench_libs})
if(TARGET stage::alloc_guard)
  target_compile_definitions(graph_bench PRIVATE STAGE_HAVE_ALLOC_GUARD=1)
endif()
