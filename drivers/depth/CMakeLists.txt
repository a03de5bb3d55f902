# stage_depth: depth frame sources of DESIGN.md section 5 (drivers/depth):
# D455 intrinsics and frames, the depth frame wire format (encoder and
# assembler, pure), the local UDP link (sender, receiver) that carries
# simulated frames to stage_planner in hil mode, recording folders of 16-bit
# PNGs (libpng, libpng-dev) and, when librealsense2 is installed, a RealSense
# camera (docs/depth.md "Sources").
file(GLOB STAGE_DEPTH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT STAGE_DEPTH_SOURCES)
  return()
endif()
find_package(PNG REQUIRED)
add_library(stage_depth ${STAGE_DEPTH_SOURCES})
add_library(stage::depth ALIAS stage_depth)
target_include_directories(stage_depth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stage_depth PUBLIC stage::core PRIVATE stage::options PNG::PNG)

# librealsense2 is not a Debian 12 package: the realsense source is built only
# where it is installed (src/realsense_source.cpp compiles its class under
# STAGE_HAVE_REALSENSE; make_realsense_source() exists either way).
find_package(realsense2 QUIET)
if(realsense2_FOUND)
  message(STATUS "stage_depth: librealsense2 ${realsense2_VERSION} found: the realsense depth source is built")
  target_link_libraries(stage_depth PRIVATE realsense2::realsense2)
  target_compile_definitions(stage_depth PUBLIC STAGE_HAVE_REALSENSE)
else()
  message(STATUS "stage_depth: librealsense2 not found: the realsense depth source is not built (frames from the UDP link or a recording folder only)")
endif()
