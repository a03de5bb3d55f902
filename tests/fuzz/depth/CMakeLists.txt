# libFuzzer target for the depth frame wire format: header parser, assembler
# and encoder. The drivers/depth sources are compiled into the fuzzer so that
# they carry its coverage instrumentation (as tests/fuzz/velodyne does).
if(NOT TARGET stage::core)
  return()
endif()
set(_depth ${CMAKE_SOURCE_DIR}/drivers/depth)
stage_add_fuzzer(depth_fuzz
  SOURCES depth_fuzz.cpp
          ${_depth}/src/frame.cpp ${_depth}/src/wire_format.cpp
          ${_depth}/src/encoder.cpp ${_depth}/src/assembler.cpp
  LIBS stage::core)
target_include_directories(depth_fuzz PRIVATE ${_depth}/include)
