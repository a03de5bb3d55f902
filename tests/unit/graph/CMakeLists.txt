# Unit tests of the graph library (rt_planner/graph, docs/graph.md "Tests"):
# storage, shortest paths on hand-made graphs, the kd-tree against a linear
# count; the no-allocation proof links the counting allocator.
if(NOT TARGET stage::graph)
  return()
endif()
stage_add_test(graph_test
  SOURCES graph_test.cpp dijkstra_test.cpp point_index_test.cpp
  LIBS stage::graph
  LABELS unit)
if(TARGET stage::alloc_guard)
  stage_add_test(graph_alloc_test
    SOURCES no_allocation_test.cpp
    LIBS stage::graph stage::alloc_guard
    LABELS unit)
endif()
