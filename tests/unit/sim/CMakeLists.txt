# Simulator unit tests (small worlds at 0.2 m so each binary runs in seconds).
if(NOT TARGET stage::sim)
  return()
endif()
stage_add_test(sim_test
  SOURCES world_test.cpp generator_test.cpp lidar_sim_test.cpp robot_test.cpp scene_test.cpp
  LIBS stage::sim stage::velodyne
  LABELS unit)
if(TARGET stage::alloc_guard)
  stage_add_test(sim_alloc_test
    SOURCES no_allocation_test.cpp
    LIBS stage::sim stage::alloc_guard
    LABELS unit)
endif()
# Base firmware simulator (pure core and node on the in-process bus); with
# the allocation guard where it exists, for the no-allocation check.
if(TARGET stage::alloc_guard)
  stage_add_test(sim_base_firmware_test SOURCES base_firmware_sim_test.cpp
                 LIBS stage::sim stage::alloc_guard LABELS unit)
  target_compile_definitions(sim_base_firmware_test PRIVATE STAGE_SIM_HAVE_ALLOC_GUARD=1)
else()
  stage_add_test(sim_base_firmware_test SOURCES base_firmware_sim_test.cpp
                 LIBS stage::sim LABELS unit)
endif()
# Run report (report.json, the two pictures), coverage and map accuracy; OpenCV reads the
# pictures back.
if(TARGET stage::sim_report)
  stage_add_test(sim_report_test SOURCES coverage_test.cpp map_accuracy_test.cpp report_test.cpp
                 LIBS stage::sim_report stage::map opencv_core opencv_imgcodecs LABELS unit)
endif()
# Depth camera simulator (D455 model, noise statistics, wire round trip;
# render allocates nothing, checked where the allocation guard exists).
if(TARGET stage::alloc_guard)
  stage_add_test(sim_depth_test SOURCES depth_sim_test.cpp
                 LIBS stage::sim stage::depth stage::alloc_guard LABELS unit)
  target_compile_definitions(sim_depth_test PRIVATE STAGE_SIM_HAVE_ALLOC_GUARD=1)
else()
  stage_add_test(sim_depth_test SOURCES depth_sim_test.cpp
                 LIBS stage::sim stage::depth LABELS unit)
endif()
