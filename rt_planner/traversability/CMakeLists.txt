# stage_traversability: the semantic traversability core of DESIGN.md section 5
# and the STAGE paper's ST image / RefinePathSegment (docs/traversability.md):
# depth frame -> per-pixel class and cost images, the robot-centred 2.5D
# traversability grid, segment-end refinement. Pure library: no threads,
# sockets or clocks. OpenCV core + imgproc only (libopencv-core-dev,
# libopencv-imgproc-dev): the product never links imgcodecs or highgui.
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
file(GLOB STAGE_TRAV_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(stage_traversability ${STAGE_TRAV_SOURCES})
add_library(stage::traversability ALIAS stage_traversability)
target_include_directories(stage_traversability PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(stage_traversability SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(stage_traversability
  PUBLIC stage::core stage::depth Eigen3::Eigen opencv_core opencv_imgproc
  PRIVATE stage::options)
