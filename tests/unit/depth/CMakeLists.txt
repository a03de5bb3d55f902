# Unit tests of the depth frame driver (drivers/depth): intrinsics, wire
# format, encoder/assembler, config, recording folders; the loopback link test is labelled
# integration (sockets, loopback only); the no-allocation proof links the
# counting allocator.
if(NOT TARGET stage::depth)
  return()
endif()
stage_add_test(depth_test
  SOURCES intrinsics_test.cpp wire_test.cpp assembler_test.cpp config_test.cpp recording_test.cpp
          realsense_source_test.cpp
  LIBS stage::depth
  LABELS unit)
# Recording folders (16-bit PNGs); OpenCV's PNG encoder, where it is
# installed, writes independent files (other bit depths, colour) for it.
set(_folder_sources folder_source_test.cpp)
set(_folder_libs stage::depth)
if(TARGET opencv_imgcodecs)
  list(APPEND _folder_sources folder_interop_test.cpp)
  list(APPEND _folder_libs opencv_core opencv_imgcodecs)
endif()
stage_add_test(depth_folder_test
  SOURCES ${_folder_sources}
  LIBS ${_folder_libs}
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
