# stage_graph: the graph code of the STAGE paper's local exploration
# (DESIGN.md section 2, docs/graph.md): fixed-capacity undirected graph for
# FormConnections / BuildSubGraph, single-source shortest paths for
# DijkstraPathsToFrontierNodes, and a kd-tree point index for
# NearestNeighboursLookup. Pure library: no threads, sockets or clocks.
#
# nanoflann (libnanoflann-dev, header-only) is used only inside
# src/point_index.cpp, so the public headers do not need it. Its CMake package
# (nanoflannConfig.cmake) is used when found, else the plain header.
find_package(nanoflann QUIET)
if(TARGET nanoflann::nanoflann)
  set(_graph_nanoflann nanoflann::nanoflann)
else()
  find_path(STAGE_NANOFLANN_INCLUDE_DIR nanoflann.hpp)
  if(NOT STAGE_NANOFLANN_INCLUDE_DIR)
    message(FATAL_ERROR "stage_graph: nanoflann.hpp not found (apt install libnanoflann-dev)")
  endif()
  add_library(stage_nanoflann INTERFACE)
  target_include_directories(stage_nanoflann SYSTEM INTERFACE ${STAGE_NANOFLANN_INCLUDE_DIR})
  set(_graph_nanoflann stage_nanoflann)
endif()
file(GLOB STAGE_GRAPH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(stage_graph ${STAGE_GRAPH_SOURCES})
add_library(stage::graph ALIAS stage_graph)
target_include_directories(stage_graph PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stage_graph PUBLIC Eigen3::Eigen PRIVATE ${_graph_nanoflann} stage::options)
