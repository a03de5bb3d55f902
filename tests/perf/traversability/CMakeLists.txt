# Traversability core per frame, grid fusion included, at the D455's two
# sizes, next to the plain per-pixel baseline (docs/perf/traversability.md).
if(NOT TARGET stage::traversability)
  return()
endif()
set(_trav_bench_libs stage::traversability)
if(TARGET stage::alloc_guard)
  list(APPEND _trav_bench_libs stage::alloc_guard)
endif()
stage_add_benchmark(traversability_bench
  SOURCES traversability_bench.cpp
  LIBS ${_trav_bench_libs})
if(TARGET stage::alloc_guard)
  target_compile_definitions(traversability_bench PRIVATE STAGE_HAVE_ALLOC_GUARD=1)
endif()
