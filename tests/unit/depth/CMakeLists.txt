# Unit tests of the depth frame driver (drivers/depth): intrinsics, wire
# format, encoder/assembler, config; the loopback link test is labelled
# integration (sockets, loopback only); the no-allocation proof links the
# counting allocator.
if(NOT TARGET stage::depth)
  return()
endif()
stage_add_test(depth_test
  SOURCES intrinsics_test.cpp wire_test.cpp assembler_test.cpp config_test.cpp recording_test.cpp
  LIBS stage::depth
  LABELS unit)
stage_add_test(depth_link_test
  SOURCES link_test.cpp udp_source_test.cpp
  LIBS stage::depth
  LABELS integration)
if(TARGET stage::alloc_guard)
  stage_add_test(depth_alloc_test
    SOURCES no_allocation_test.cpp
    LIBS stage::depth stage::alloc_guard
    LABELS unit)
endif()
