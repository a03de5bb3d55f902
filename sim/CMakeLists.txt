# stage_sim: simulator ground truth (OctoMap worlds, procedural generator,
# scene changes), the VLP-16 packet simulator and robot models. Pure library:
# no threads, sockets or clocks. Needs OctoMap (liboctomap-dev) and the
# velodyne driver (packet layout and calibration); mesh import needs assimp
# (libassimp-dev) and is left out without it.
if(NOT octomap_FOUND AND NOT OCTOMAP_FOUND)
  message(STATUS "stage_sim: OctoMap not found (apt install liboctomap-dev); sim skipped")
  return()
endif()
if(NOT TARGET stage::velodyne)
  message(STATUS "stage_sim: stage::velodyne missing; sim skipped")
  return()
endif()
find_package(assimp QUIET)

set(STAGE_SIM_SOURCES
  src/world.cpp
  src/generator.cpp
  src/scene.cpp
  src/lidar_sim.cpp
  src/depth_sim.cpp
  src/robot.cpp
  src/base_firmware_sim.cpp)
if(assimp_FOUND)
  list(APPEND STAGE_SIM_SOURCES src/mesh_import.cpp)
else()
  message(STATUS "stage_sim: assimp not found (apt install libassimp-dev); mesh import disabled")
  list(APPEND STAGE_SIM_SOURCES src/mesh_import_none.cpp)
endif()
add_library(stage_sim_lib ${STAGE_SIM_SOURCES})
add_library(stage::sim ALIAS stage_sim_lib)
target_include_directories(stage_sim_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
if(TARGET octomap)
  target_link_libraries(stage_sim_lib PUBLIC octomap octomath)
else()
  target_include_directories(stage_sim_lib SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
  target_link_libraries(stage_sim_lib PUBLIC ${OCTOMAP_LIBRARIES})
endif()
target_link_libraries(stage_sim_lib PUBLIC stage::core stage::fw stage::velodyne stage::depth Eigen3::Eigen
                      PRIVATE stage::options)
if(assimp_FOUND)
  target_compile_definitions(stage_sim_lib PUBLIC STAGE_SIM_HAVE_ASSIMP=1)
  if(TARGET assimp::assimp)
    target_link_libraries(stage_sim_lib PRIVATE assimp::assimp)
  else()
    target_include_directories(stage_sim_lib SYSTEM PRIVATE ${ASSIMP_INCLUDE_DIRS})
    target_link_libraries(stage_sim_lib PRIVATE ${ASSIMP_LIBRARIES})
  endif()
endif()

# stage_sim_report: the run report of stage_sim (report.json, map_topdown.png,
# explored_volume.png) and the coverage of the reachable free volume
# (docs/sim_report.md). Needs OpenCV (libopencv-dev: core, imgproc,
# imgcodecs), nlohmann_json (nlohmann-json3-dev) and the world model.
# OpenCV and nlohmann_json are found by the top-level CMakeLists.txt.
if(NOT OpenCV_FOUND)
  message(STATUS "stage_sim_report: OpenCV not found (apt install libopencv-dev); report skipped")
elseif(NOT nlohmann_json_FOUND)
  message(STATUS "stage_sim_report: nlohmann_json not found (apt install nlohmann-json3-dev); report skipped")
elseif(NOT TARGET stage::map)
  message(STATUS "stage_sim_report: stage::map missing; report skipped")
else()
  add_library(stage_sim_report src/report.cpp src/coverage.cpp src/map_accuracy.cpp)
  add_library(stage::sim_report ALIAS stage_sim_report)
  target_include_directories(stage_sim_report PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_include_directories(stage_sim_report SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(stage_sim_report
    PUBLIC stage::sim stage::map nlohmann_json::nlohmann_json
    PRIVATE stage::traversability
    PRIVATE opencv_core opencv_imgproc opencv_imgcodecs stage::options)
endif()
