// Mesh worlds (docs/simulator.md "Worlds"): an STL / OBJ /
// PLY mesh read through assimp and voxelised (every voxel a triangle
// touches becomes solid). Available when the library was built with assimp
// (STAGE_SIM_HAVE_ASSIMP). Not real-time safe.
#pragma once

#include <string>

#include "stage/sim/world.hpp"

namespace stage::sim {

/// True when mesh import is compiled in.
bool mesh_import_available() noexcept;

/// Voxelises the mesh at `resolution_m` (scaled by `scale`, e.g. 0.001 for
/// millimetre files). Throws std::runtime_error for an unreadable file or an
/// empty mesh, and when mesh import is not available.
World import_mesh(const std::string& path, double resolution_m, double scale = 1.0);

}  // namespace stage::sim
