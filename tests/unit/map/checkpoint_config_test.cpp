// Unit tests of stage::map checkpoints (atomic save, CRC, truncation refused
// while the previous checkpoint stays usable) and of MapConfig loading.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "stage/core/config.hpp"
#include "stage/map/world_model.hpp"
#include "synthetic_scans.hpp"

namespace stage::map {
namespace {

namespace fs = std::filesystem;

MapConfig small_config() {
  MapConfig c;
  c.resolution_m = 0.2;
  c.max_hit_range_m = 10.0;
  c.max_free_range_m = 10.0;
  c.window_x_m = 8.0;
  c.window_y_m = 8.0;
  c.window_z_m = 4.0;
  c.recenter_distance_m = 1.0;
  c.max_frontiers = 1u << 14;
  c.max_outside_keys = 1u << 16;
  return c;
}

void scan_room(WorldModel& map, double az_end) {
  const auto world = testing::box_room({-2.1, -2.1, 0.1}, {2.1, 2.1, 2.3});
  testing::SensorModel m;
  m.rings = 32;
  m.min_elevation_deg = -60;
  m.max_elevation_deg = 60;
  m.azimuths = 240;
  const Eigen::Isometry3d T = testing::pose_at(0.03, 0.07, 1.05);
  const auto pts = testing::make_scan(world, [&](double) { return T; }, m, -3.2, az_end);
  ScanView scan{pts, stage::core::time_from_ns(0), stage::core::time_from_ns(100'000'000)};
  ASSERT_TRUE(map.integrate(scan, T).ok);
}

class Checkpoint : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(STAGE_BINARY_DIR) / ("map_checkpoint_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(Checkpoint, RoundTripRestoresMapAndFrontiers) {
  WorldModel map(small_config());
  scan_room(map, 0.0);  // half the room: frontiers exist
  ASSERT_GT(map.frontier_count(), 0u);
  const std::string path = (dir_ / "map.ckpt").string();
  const CheckpointResult saved = map.save_checkpoint(path);
  ASSERT_TRUE(saved.ok) << saved.message;
  // No temporary file is left behind.
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++files;
  EXPECT_EQ(files, 1u);

  WorldModel restored(small_config());
  const CheckpointResult loaded = restored.load_checkpoint(path);
  ASSERT_TRUE(loaded.ok) << loaded.message;
  EXPECT_EQ(restored.frontier_count(), map.frontier_count());
  EXPECT_EQ(restored.tree().size(), map.tree().size());
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(2.1, -1.0, 1.1), Eigen::Vector3d(1.0, -0.5, 1.1),
                                   Eigen::Vector3d(-1.5, 0.5, 1.1), Eigen::Vector3d(5.0, 0.0, 1.0)}) {
    EXPECT_EQ(restored.occupancy(p), map.occupancy(p)) << p.transpose();
  }
  map.for_each_frontier([&](const Eigen::Vector3d& p) { EXPECT_TRUE(restored.is_frontier(p)); });
  // The restored map keeps integrating (resumes the mission).
  scan_room(restored, 3.2);
  EXPECT_LT(restored.frontier_count(), map.frontier_count());
}

// save_checkpoint = serialize_checkpoint + write_checkpoint_file (the split
// stage_planner's checkpoint writer thread uses): the same bytes.
TEST_F(Checkpoint, SerializeThenWriteGivesTheSameFileAsSave) {
  WorldModel map(small_config());
  scan_room(map, 0.0);
  const std::string a = (dir_ / "a.ckpt").string();
  const std::string b = (dir_ / "b.ckpt").string();
  ASSERT_TRUE(map.save_checkpoint(a).ok);
  std::string bytes;
  ASSERT_TRUE(map.serialize_checkpoint(bytes).ok);
  ASSERT_TRUE(WorldModel::write_checkpoint_file(b, bytes).ok);
  const auto read = [](const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream all;
    all << in.rdbuf();
    return all.str();
  };
  EXPECT_EQ(read(a), read(b));
  EXPECT_EQ(read(b), bytes);
  // A directory that does not exist: a clear error, nothing written.
  const CheckpointResult r = WorldModel::write_checkpoint_file((dir_ / "missing" / "c.ckpt").string(), bytes);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("c.ckpt"), std::string::npos) << r.message;
}

// A region checkpoint holds the voxels and frontiers inside the box only.
TEST_F(Checkpoint, RegionCheckpointKeepsTheBoxOnly) {
  WorldModel map(small_config());
  scan_room(map, 0.0);
  const std::string path = (dir_ / "region.ckpt").string();
  const Eigen::Vector3d lo(0.0, -2.5, 0.0);
  const Eigen::Vector3d hi(2.5, 2.5, 2.5);
  const CheckpointResult saved = map.save_checkpoint_region(path, lo, hi);
  ASSERT_TRUE(saved.ok) << saved.message;
  WorldModel part(small_config());
  ASSERT_TRUE(part.load_checkpoint(path).ok);
  // Inside: as the full map (the +x wall, free space); outside: unknown.
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(2.1, -1.0, 1.1), Eigen::Vector3d(1.0, -0.5, 1.1)}) {
    EXPECT_EQ(part.occupancy(p), map.occupancy(p)) << p.transpose();
    EXPECT_NE(part.occupancy(p), Occupancy::kUnknown) << p.transpose();
  }
  EXPECT_NE(map.occupancy({-1.5, -1.0, 1.1}), Occupancy::kUnknown);
  EXPECT_EQ(part.occupancy({-1.5, -1.0, 1.1}), Occupancy::kUnknown);
  std::size_t inside = 0;
  map.for_each_frontier([&](const Eigen::Vector3d& p) {
    const bool in = (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
    EXPECT_EQ(part.is_frontier(p), in) << p.transpose();
    inside += in ? 1 : 0;
  });
  EXPECT_EQ(part.frontier_count(), inside);
  EXPECT_GT(inside, 0u);
  EXPECT_FALSE(map.save_checkpoint_region(path, hi, lo).ok);  // corners out of order
}

TEST_F(Checkpoint, TruncatedCheckpointIsRefusedAndPreviousStaysUsable) {
  WorldModel map(small_config());
  scan_room(map, 0.0);
  const std::string good = (dir_ / "good.ckpt").string();
  ASSERT_TRUE(map.save_checkpoint(good).ok);
  scan_room(map, 3.2);
  const std::string newer = (dir_ / "newer.ckpt").string();
  ASSERT_TRUE(map.save_checkpoint(newer).ok);
  const auto full_size = fs::file_size(newer);
  fs::resize_file(newer, full_size / 2);

  WorldModel restored(small_config());
  scan_room(restored, -2.0);  // some state that a failed load must not disturb
  const std::size_t size_before = restored.tree().size();
  const CheckpointResult bad = restored.load_checkpoint(newer);
  EXPECT_FALSE(bad.ok);
  EXPECT_NE(bad.message.find("truncated"), std::string::npos) << bad.message;
  EXPECT_EQ(restored.tree().size(), size_before);
  fs::resize_file(newer, 20);  // shorter than the header
  EXPECT_NE(restored.load_checkpoint(newer).message.find("truncated"), std::string::npos);

  const CheckpointResult ok = restored.load_checkpoint(good);
  ASSERT_TRUE(ok.ok) << ok.message;
  EXPECT_EQ(restored.occupancy({2.1, -1.0, 1.1}), Occupancy::kOccupied);
}

TEST_F(Checkpoint, CorruptedPayloadAndWrongResolutionAreRefused) {
  WorldModel map(small_config());
  scan_room(map, 0.0);
  const std::string path = (dir_ / "map.ckpt").string();
  ASSERT_TRUE(map.save_checkpoint(path).ok);
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(200);
    char c = 0;
    f.read(&c, 1);
    f.seekp(200);
    c = static_cast<char>(c ^ 0x5A);
    f.write(&c, 1);
  }
  WorldModel restored(small_config());
  const CheckpointResult r = restored.load_checkpoint(path);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("CRC"), std::string::npos) << r.message;
  EXPECT_FALSE(restored.load_checkpoint((dir_ / "missing.ckpt").string()).ok);

  ASSERT_TRUE(map.save_checkpoint(path).ok);
  MapConfig other = small_config();
  other.resolution_m = 0.25;
  WorldModel coarse(other);
  const CheckpointResult res = coarse.load_checkpoint(path);
  EXPECT_FALSE(res.ok);
  EXPECT_NE(res.message.find("resolution"), std::string::npos) << res.message;
}

TEST(MapConfig, ReadsYamlWithRangesAndCrossChecks) {
  const std::string yaml =
      "resolution_m: 0.1\nprob_hit: 0.8\nmax_hit_range_m: 40\nwindow_x_m: 24\nfrontier_connectivity: 6\n"
      "frontier_min_unknown: 2\nunknown_traversable: true\n";
  MapConfig c;
  stage::core::config::load_string(yaml, "map.yaml", [&](stage::core::config::Node& n) { read_config(n, c); });
  EXPECT_DOUBLE_EQ(c.resolution_m, 0.1);
  EXPECT_DOUBLE_EQ(c.prob_hit, 0.8);
  EXPECT_DOUBLE_EQ(c.max_hit_range_m, 40.0);
  EXPECT_EQ(c.frontier_connectivity, Connectivity::k6);
  EXPECT_EQ(c.frontier_min_unknown, 2u);
  EXPECT_TRUE(c.unknown_traversable);
  EXPECT_DOUBLE_EQ(c.window_y_m, MapConfig{}.window_y_m);
  EXPECT_NO_THROW(WorldModel{c});

  MapConfig bad;
  EXPECT_THROW(stage::core::config::load_string("resolution_m: 0.05\n", "map.yaml",
                                                [&](stage::core::config::Node& n) { read_config(n, bad); }),
               stage::core::config::ConfigError);
  EXPECT_THROW(stage::core::config::load_string("frontier_connectivity: 6\nfrontier_min_unknown: 9\n", "map.yaml",
                                                [&](stage::core::config::Node& n) { read_config(n, bad); }),
               stage::core::config::ConfigError);
  EXPECT_THROW(stage::core::config::load_string("no_such_key: 1\n", "map.yaml",
                                                [&](stage::core::config::Node& n) { read_config(n, bad); }),
               stage::core::config::ConfigError);
  MapConfig code = MapConfig{};
  code.resolution_m = 0.5;
  EXPECT_THROW(WorldModel{code}, std::invalid_argument);
}

}  // namespace
}  // namespace stage::map
