# Depth camera simulator render time on a generated cave (docs/depth.md
# "Render time"), and wire format encode + assemble throughput.
if(NOT TARGET stage::sim OR NOT TARGET stage::depth)
  return()
endif()
stage_add_benchmark(depth_bench
  SOURCES depth_bench.cpp
  LIBS stage::sim stage::depth
  ARGS "--benchmark_filter=BM_(Render/212|EncodeAssemble)")
