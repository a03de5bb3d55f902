# stage_depth: depth frame sources of DESIGN.md section 5 (drivers/depth):
# D455 intrinsics and frames, the depth frame wire format (encoder and
# assembler, pure), the local UDP link (sender, receiver) that carries
# simulated frames to stage_planner in hil mode, recording folders of 16-bit
# PNGs (libpng, libpng-dev; docs/depth.md "Sources").
file(GLOB STAGE_DEPTH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT STAGE_DEPTH_SOURCES)
  return()
endif()
find_package(PNG REQUIRED)
add_library(stage_depth ${STAGE_DEPTH_SOURCES})
add_library(stage::depth ALIAS stage_depth)
target_include_directories(stage_depth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stage_depth PUBLIC stage::core PRIVATE stage::options PNG::PNG)
