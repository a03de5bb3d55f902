// Checkpoints of M_G and its frontier set (docs/world_model.md,
// "Checkpoints"). File layout, little-endian:
//   header (48 bytes): magic "STGMAPCK", u32 version, u32 header size,
//     f64 resolution [m], u64 tree bytes, u64 frontier count,
//     u32 CRC32 of the payload, u32 CRC32 of the preceding header bytes
//   payload: the OcTree in OctoMap's full .ot stream (AbstractOcTree::write),
//     then frontier keys, 3 x u16 each.
// CRC32 is zlib's crc32() (IEEE 802.3 polynomial), from the Debian package.
// Writes are atomic: a temporary file in the target's directory, fsync,
// rename over the target, fsync of the directory.
#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "ray_walk.hpp"
#include "stage/map/world_model.hpp"

namespace stage::map {

namespace {

constexpr char kMagic[8] = {'S', 'T', 'G', 'M', 'A', 'P', 'C', 'K'};
constexpr std::uint32_t kVersion = 1;
constexpr std::size_t kHeaderBytes = 48;

std::uint32_t crc32_of(const char* data, std::size_t size) {
  uLong crc = crc32(0L, Z_NULL, 0);
  // zlib takes uInt lengths: feed large buffers in chunks.
  while (size > 0) {
    const std::size_t chunk = std::min<std::size_t>(size, 1u << 30);
    crc = crc32(crc, reinterpret_cast<const Bytef*>(data), static_cast<uInt>(chunk));
    data += chunk;
    size -= chunk;
  }
  return static_cast<std::uint32_t>(crc);
}

template <class T>
void put(std::string& s, T v) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // x86-64 and aarch64 Linux are little-endian
  s.append(reinterpret_cast<const char*>(b), sizeof(T));
}
template <class T>
T get(const std::string& s, std::size_t at) {
  T v;
  std::memcpy(&v, s.data() + at, sizeof(T));
  return v;
}

std::string errno_text() { return std::strerror(errno); }

bool write_all(int fd, const std::string& data) {
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    done += static_cast<std::size_t>(n);
  }
  return true;
}

// The file's bytes: header, then `payload` (the .ot stream, then
// `frontier_count` packed keys).
std::string checkpoint_bytes(double resolution_m, const std::string& payload, std::size_t tree_bytes,
                             std::uint64_t frontier_count) {
  std::string bytes;
  bytes.reserve(kHeaderBytes + payload.size());
  bytes.append(kMagic, sizeof(kMagic));
  put<std::uint32_t>(bytes, kVersion);
  put<std::uint32_t>(bytes, static_cast<std::uint32_t>(kHeaderBytes));
  put<double>(bytes, resolution_m);
  put<std::uint64_t>(bytes, tree_bytes);
  put<std::uint64_t>(bytes, frontier_count);
  put<std::uint32_t>(bytes, crc32_of(payload.data(), payload.size()));
  put<std::uint32_t>(bytes, crc32_of(bytes.data(), bytes.size()));
  bytes.append(payload);
  return bytes;
}

}  // namespace

CheckpointResult WorldModel::serialize_checkpoint(std::string& out) {
  flush();
  std::ostringstream tree_stream(std::ios::binary);
  if (!tree_->write(tree_stream)) return {false, "OcTree::write failed"};
  std::string payload = std::move(tree_stream).str();
  const std::size_t tree_bytes = payload.size();
  std::uint64_t frontier_count = 0;
  frontiers_.for_each([&](std::uint64_t packed) {
    const octomap::OcTreeKey k = unpack_key(packed);
    for (int i = 0; i < 3; ++i) put<std::uint16_t>(payload, k.k[i]);
    ++frontier_count;
  });
  out = checkpoint_bytes(config_.resolution_m, payload, tree_bytes, frontier_count);
  return {true, {}};
}

CheckpointResult WorldModel::save_checkpoint(const std::string& path) {
  std::string bytes;
  const CheckpointResult r = serialize_checkpoint(bytes);
  if (!r.ok) return {false, "checkpoint " + path + ": " + r.message};
  return write_checkpoint_file(path, bytes);
}

CheckpointResult WorldModel::write_checkpoint_file(const std::string& path, const std::string& bytes) {
  const std::filesystem::path target(path);
  const std::filesystem::path dir = target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  // mkstemp template: six 'X' replaced by a unique suffix.
  std::string tmp = (dir / (target.filename().string() + ".tmp." + std::string(6, 'X'))).string();
  const int fd = ::mkstemp(tmp.data());
  if (fd < 0) return {false, "checkpoint " + path + ": cannot create a temporary file: " + errno_text()};
  const bool written = write_all(fd, bytes) && ::fsync(fd) == 0;
  const std::string write_error = written ? std::string() : errno_text();
  ::close(fd);
  if (!written) {
    ::unlink(tmp.c_str());
    return {false, "checkpoint " + path + ": write failed: " + write_error};
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string e = errno_text();
    ::unlink(tmp.c_str());
    return {false, "checkpoint " + path + ": rename failed: " + e};
  }
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    const bool synced = ::fsync(dfd) == 0;
    ::close(dfd);
    if (!synced) return {false, "checkpoint " + path + ": directory fsync failed: " + errno_text()};
  }
  return {true, {}};
}

CheckpointResult WorldModel::save_checkpoint_region(const std::string& path, const Eigen::Vector3d& lo,
                                                    const Eigen::Vector3d& hi) {
  if (!lo.allFinite() || !hi.allFinite() || (lo.array() > hi.array()).any()) {
    return {false, "checkpoint " + path + ": the region's corners must be finite and ordered"};
  }
  flush();
  octomap::OcTreeKey klo;
  octomap::OcTreeKey khi;
  if (!detail::key_checked(*tree_, lo.x(), lo.y(), lo.z(), klo) ||
      !detail::key_checked(*tree_, hi.x(), hi.y(), hi.z(), khi)) {
    return {false, "checkpoint " + path + ": the region leaves the map's key range"};
  }
  octomap::OcTree crop(config_.resolution_m);
  const unsigned max_depth = tree_->getTreeDepth();
  for (auto it = tree_->begin_leafs_bbx(klo, khi), end = tree_->end_leafs_bbx(); it != end; ++it) {
    // A pruned leaf above the finest depth covers side^3 voxels from its
    // lower corner (getIndexKey); copy those inside the region.
    const octomap::OcTreeKey base = it.getIndexKey();
    const int side = 1 << (max_depth - it.getDepth());
    const float value = it->getLogOdds();
    for (int dx = 0; dx < side; ++dx)
      for (int dy = 0; dy < side; ++dy)
        for (int dz = 0; dz < side; ++dz) {
          const int x = base.k[0] + dx, y = base.k[1] + dy, z = base.k[2] + dz;
          if (x < klo.k[0] || x > khi.k[0] || y < klo.k[1] || y > khi.k[1] || z < klo.k[2] || z > khi.k[2]) continue;
          crop.setNodeValue(octomap::OcTreeKey(static_cast<octomap::key_type>(x), static_cast<octomap::key_type>(y),
                                               static_cast<octomap::key_type>(z)),
                            value, /*lazy_eval=*/true);
        }
  }
  crop.updateInnerOccupancy();
  crop.prune();
  std::ostringstream tree_stream(std::ios::binary);
  if (!crop.write(tree_stream)) return {false, "checkpoint " + path + ": OcTree::write failed"};
  std::string payload = std::move(tree_stream).str();
  const std::size_t tree_bytes = payload.size();
  std::uint64_t frontier_count = 0;
  frontiers_.for_each([&](std::uint64_t packed) {
    const octomap::OcTreeKey k = unpack_key(packed);
    for (int i = 0; i < 3; ++i) {
      if (k.k[i] < klo.k[i] || k.k[i] > khi.k[i]) return;
    }
    for (int i = 0; i < 3; ++i) put<std::uint16_t>(payload, k.k[i]);
    ++frontier_count;
  });
  return write_checkpoint_file(path, checkpoint_bytes(config_.resolution_m, payload, tree_bytes, frontier_count));
}

CheckpointResult WorldModel::load_checkpoint(const std::string& path) {
  const auto fail = [&](const std::string& why) { return CheckpointResult{false, "checkpoint " + path + ": " + why}; };
  std::string data;
  {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return fail("cannot open: " + errno_text());
    char buf[1 << 16];
    for (;;) {
      const ssize_t n = ::read(fd, buf, sizeof(buf));
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        const std::string e = errno_text();
        ::close(fd);
        return fail("read failed: " + e);
      }
      if (n == 0) break;
      data.append(buf, static_cast<std::size_t>(n));
    }
    ::close(fd);
  }
  if (data.size() < kHeaderBytes) return fail("truncated (" + std::to_string(data.size()) + " bytes, header needs 48)");
  if (std::memcmp(data.data(), kMagic, sizeof(kMagic)) != 0) return fail("not a stage map checkpoint (bad magic)");
  if (get<std::uint32_t>(data, kHeaderBytes - 4) != crc32_of(data.data(), kHeaderBytes - 4))
    return fail("header CRC mismatch (corrupted)");
  const auto version = get<std::uint32_t>(data, 8);
  if (version != kVersion) return fail("unsupported version " + std::to_string(version));
  const auto resolution = get<double>(data, 16);
  const auto tree_bytes = get<std::uint64_t>(data, 24);
  const auto frontier_count = get<std::uint64_t>(data, 32);
  const auto payload_crc = get<std::uint32_t>(data, 40);
  if (std::fabs(resolution - config_.resolution_m) > 1e-9)
    return fail("resolution " + std::to_string(resolution) + " m differs from the configured " +
                std::to_string(config_.resolution_m) + " m");
  if (frontier_count > config_.max_frontiers) return fail("more frontiers than max_frontiers");
  const std::uint64_t expected = kHeaderBytes + tree_bytes + 6 * frontier_count;
  if (tree_bytes > data.size() || data.size() != expected)
    return fail("truncated or oversized (" + std::to_string(data.size()) + " bytes, header says " +
                std::to_string(expected) + ")");
  if (crc32_of(data.data() + kHeaderBytes, data.size() - kHeaderBytes) != payload_crc)
    return fail("payload CRC mismatch (corrupted)");

  std::istringstream tree_stream(data.substr(kHeaderBytes, tree_bytes), std::ios::binary);
  std::unique_ptr<octomap::AbstractOcTree> abstract(octomap::AbstractOcTree::read(tree_stream));
  auto* loaded = dynamic_cast<octomap::OcTree*>(abstract.get());
  if (loaded == nullptr) return fail("the payload is not an OcTree .ot stream");
  if (std::fabs(loaded->getResolution() - config_.resolution_m) > 1e-9) return fail("tree resolution mismatch");
  abstract.release();
  std::unique_ptr<octomap::OcTree> tree(loaded);
  tree->setProbHit(config_.prob_hit);
  tree->setProbMiss(config_.prob_miss);
  tree->setClampingThresMin(config_.clamp_min);
  tree->setClampingThresMax(config_.clamp_max);
  tree->setOccupancyThres(config_.occupancy_threshold);

  // Commit: nothing above touched the current map.
  tree_ = std::move(tree);
  frontiers_.clear();
  std::size_t at = kHeaderBytes + tree_bytes;
  for (std::uint64_t i = 0; i < frontier_count; ++i, at += 6) {
    frontiers_.insert(pack_key(octomap::OcTreeKey(get<std::uint16_t>(data, at), get<std::uint16_t>(data, at + 2),
                                                  get<std::uint16_t>(data, at + 4))));
  }
  reset_window();
  scans_since_flush_ = 0;
  ++revision_;
  return {true, {}};
}

}  // namespace stage::map
