# Unit tests of the VLP-16 decoder, time mapping, scan assembly and config.
if(NOT TARGET stage::velodyne)
  return()
endif()
stage_add_test(velodyne_test
  SOURCES decoder_test.cpp time_sync_test.cpp scan_assembler_test.cpp config_test.cpp
          veloview_reference_test.cpp in_place_assembly_test.cpp
  LIBS stage::velodyne
  LABELS unit)
if(TARGET stage::alloc_guard)
  stage_add_test(velodyne_alloc_test
    SOURCES no_allocation_test.cpp
    LIBS stage::velodyne stage::alloc_guard
    LABELS unit)
endif()
