// VLP-16 simulator (docs/simulator.md "VLP-16 sensor model"; VLP-16 User
// Manual chapter 9: data packet = 12 blocks x 2 firing sequences x 16 lasers,
// 110.592 us per block; position packet). Ray-casts the ground truth from the
// sensor pose along the sweep and emits byte-exact packets that
// stage::velodyne's decoder (kRos convention) turns back into points on the
// surfaces. Pure: the caller passes the time and the pose; it paces and
// sends the packets. Construction may throw; next_packets() is real-time
// safe (noexcept, no allocation of its own; OctoMap ray casts only read).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/sim/random.hpp"
#include "stage/sim/world.hpp"
#include "stage/velodyne/calibration.hpp"
#include "stage/velodyne/packet.hpp"

namespace stage::sim {

/// Sensor pose in the world frame (sensor frame: x forward, y left, z up).
struct Pose {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

/// Linear / spherical interpolation, s in [0, 1].
Pose interpolate(const Pose& a, const Pose& b, double s) noexcept;

/// `child` given in the frame of `parent` (e.g. the sensor mount on the robot
/// base), expressed in the parent's frame of reference.
Pose compose(const Pose& parent, const Pose& child) noexcept;

/// Where the sensor is at a time. Implementations must be real-time safe.
class PoseSource {
 public:
  virtual ~PoseSource() = default;
  virtual Pose pose_at(core::Time t) const noexcept = 0;
};

/// Two poses: interpolated between t0 and t1, held outside.
class LinearPoseSource final : public PoseSource {
 public:
  LinearPoseSource(core::Time t0, const Pose& p0, core::Time t1, const Pose& p1) noexcept
      : t0_(t0), t1_(t1), p0_(p0), p1_(p1) {}
  explicit LinearPoseSource(const Pose& p) noexcept : LinearPoseSource({}, p, {}, p) {}
  Pose pose_at(core::Time t) const noexcept override;

 private:
  core::Time t0_, t1_;
  Pose p0_, p1_;
};

struct LidarSimOptions {
  /// Rotation rate [rpm], 300..1200 (VLP-16 range).
  double rpm = 600.0;
  /// Gaussian range noise [m] and the probability of a missing return.
  double range_noise_sigma_m = 0.01;
  double dropout_probability = 0.0;
  /// Farther surfaces give no return [m] (VLP-16: 100 m).
  double max_range_m = 100.0;
  /// Azimuth at the start time [deg].
  double start_azimuth_deg = 0.0;
  /// One position packet per this period [us]; the real capture
  /// (docs/simulator.md) has 1902 data / 367 position packets: 6878 us.
  double position_period_us = 6878.0;
  /// Device clock = simulation time + this [us], wrapped past the hour.
  std::int64_t device_clock_offset_us = 0;
  std::uint8_t product_id = static_cast<std::uint8_t>(velodyne::ProductId::kVlp16);
  std::uint64_t seed = 1;
};

void read_config(core::config::Node& node, LidarSimOptions& out);

/// One emitted UDP payload with the time it leaves the sensor.
struct SimPacket {
  core::Time send_time{};
  std::uint16_t size = 0;  ///< 1206 (data) or 512 (position)
  std::uint16_t port = 0;  ///< 2368 (data) or 8308 (position)
  std::array<std::uint8_t, velodyne::kDataPacketSize> bytes{};
  std::span<const std::uint8_t> payload() const noexcept { return {bytes.data(), size}; }
  bool is_data() const noexcept { return size == velodyne::kDataPacketSize; }
};

struct LidarSimCounters {
  std::uint64_t data_packets = 0;
  std::uint64_t position_packets = 0;
  std::uint64_t rays = 0;
  std::uint64_t returns = 0;
  std::uint64_t dropouts = 0;
};

/// Data packet period: 12 blocks x 110.592 us (about 753.5 packets/s at any rpm).
inline constexpr core::Duration kDataPacketPeriod{
    static_cast<std::int64_t>(velodyne::kBlocksPerPacket) * velodyne::kBlockPeriodNs};

class Vlp16Simulator {
 public:
  /// The first packet's first firing is at `start`. Throws
  /// std::invalid_argument for options out of range. `world` must outlive it.
  Vlp16Simulator(const World& world, const velodyne::Calibration& calibration,
                 const LidarSimOptions& options, core::Time start);

  /// Writes the packets whose send time is <= until, in send-time order, into
  /// `out` (at most out.size(); the rest follow on the next call). Each data
  /// packet asks `poses` for the poses at its first and last firing and
  /// interpolates per firing. Returns the number written. Real-time safe.
  std::size_t next_packets(core::Time until, const PoseSource& poses,
                           std::span<SimPacket> out) noexcept;

  /// Send time of the next packet.
  core::Time next_send_time() const noexcept;
  const LidarSimCounters& counters() const noexcept { return counters_; }
  const LidarSimOptions& options() const noexcept { return options_; }

 private:
  void make_data_packet(const PoseSource& poses, SimPacket& out) noexcept;
  void make_position_packet(SimPacket& out) noexcept;
  std::uint32_t device_time_us(core::Time t) const noexcept;
  double azimuth_deg_at(core::Time t) const noexcept;

  const World& world_;
  velodyne::Calibration calibration_;
  LidarSimOptions options_;
  core::Time start_;
  core::Duration position_period_{};
  std::uint64_t next_data_ = 0;      ///< index of the next data packet
  std::uint64_t next_position_ = 0;  ///< index of the next position packet
  SimRng rng_;
  LidarSimCounters counters_{};
};

}  // namespace stage::sim
