if(NOT TARGET stage::map)
  return()
endif()
stage_add_test(map_world_model_test
  SOURCES world_model_test.cpp
  LIBS stage::map
  LABELS unit)
target_include_directories(map_world_model_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../perf/map)
stage_add_test(map_checkpoint_config_test
  SOURCES checkpoint_config_test.cpp
  LIBS stage::map
  LABELS unit)
target_include_directories(map_checkpoint_config_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../perf/map)
if(TARGET stage::alloc_guard)
  stage_add_test(map_no_alloc_test
    SOURCES no_alloc_test.cpp
    LIBS stage::map stage::alloc_guard
    LABELS unit)
  target_include_directories(map_no_alloc_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../perf/map)
endif()
# Pose history ring and per-point deskew (docs/world_model.md, "Pose history and deskew").
stage_add_test(map_pose_history_test
  SOURCES pose_history_test.cpp
  LIBS stage::map
  LABELS unit)
target_include_directories(map_pose_history_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../perf/map)
# Queries of local exploration: gain along rays, windowed frontiers (docs/local_exploration.md).
stage_add_test(map_local_queries_test
  SOURCES local_queries_test.cpp
  LIBS stage::map
  LABELS unit)
target_include_directories(map_local_queries_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../perf/map)
