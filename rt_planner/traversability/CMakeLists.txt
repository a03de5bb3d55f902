# stage_traversability: the semantic traversability core of DESIGN.md section 5
# and the STAGE paper's ST image / RefinePathSegment (docs/traversability.md):
# depth frame -> per-pixel class and cost images, the robot-centred 2.5D
# traversability grid, segment-end refinement. Pure library: no threads,
# sockets or clocks. OpenCV core + imgproc only (libopencv-core-dev,
# libopencv-imgproc-dev): the product never links imgcodecs or highgui.
#
# OpenCV's CMake package (OpenCVConfig.cmake) ships in libopencv-dev, which the
# arm64 sysroot does not carry (it pulls ~480 packages): without it the two
# components are found as plain headers and libraries.
find_package(OpenCV QUIET COMPONENTS core imgproc)
if(OpenCV_FOUND)
  set(_trav_opencv opencv_core opencv_imgproc)
  set(_trav_opencv_include ${OpenCV_INCLUDE_DIRS})
else()
  find_path(STAGE_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4)
  find_library(STAGE_OPENCV_CORE_LIBRARY opencv_core)
  find_library(STAGE_OPENCV_IMGPROC_LIBRARY opencv_imgproc)
  if(NOT STAGE_OPENCV_INCLUDE_DIR OR NOT STAGE_OPENCV_CORE_LIBRARY OR NOT STAGE_OPENCV_IMGPROC_LIBRARY)
    message(FATAL_ERROR "stage_traversability: OpenCV core + imgproc not found "
                        "(apt install libopencv-core-dev libopencv-imgproc-dev)")
  endif()
  message(STATUS "stage_traversability: OpenCV core + imgproc without OpenCVConfig.cmake: "
                 "${STAGE_OPENCV_CORE_LIBRARY}, ${STAGE_OPENCV_IMGPROC_LIBRARY}")
  set(_trav_opencv ${STAGE_OPENCV_CORE_LIBRARY} ${STAGE_OPENCV_IMGPROC_LIBRARY})
  set(_trav_opencv_include ${STAGE_OPENCV_INCLUDE_DIR})
endif()
file(GLOB STAGE_TRAV_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(stage_traversability ${STAGE_TRAV_SOURCES})
add_library(stage::traversability ALIAS stage_traversability)
target_include_directories(stage_traversability PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(stage_traversability SYSTEM PUBLIC ${_trav_opencv_include})
target_link_libraries(stage_traversability
  PUBLIC stage::core stage::depth Eigen3::Eigen ${_trav_opencv}
  PRIVATE stage::options)
