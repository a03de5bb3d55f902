// Depth frame sources: see stage/depth/source.hpp.
#include "stage/depth/source.hpp"

namespace stage::depth {

bool realsense_available() noexcept {
#ifdef STAGE_HAVE_REALSENSE
  return true;
#else
  return false;
#endif
}

}  // namespace stage::depth
