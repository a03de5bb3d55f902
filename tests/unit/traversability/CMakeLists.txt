# Unit tests of the traversability core (rt_planner/traversability,
# docs/traversability.md "Tests"): synthetic depth frames made in the test;
# the no-allocation proof links the counting allocator.
if(NOT TARGET stage::traversability)
  return()
endif()
stage_add_test(traversability_test
  SOURCES traversability_test.cpp
  LIBS stage::traversability
  LABELS unit)
target_include_directories(traversability_test PRIVATE ${CMAKE_SOURCE_DIR}/tests/perf/traversability)
if(TARGET stage::alloc_guard)
  stage_add_test(traversability_alloc_test
    SOURCES no_allocation_test.cpp
    LIBS stage::traversability stage::alloc_guard
    LABELS unit)
  target_include_directories(traversability_alloc_test PRIVATE ${CMAKE_SOURCE_DIR}/tests/perf/traversability)
endif()
