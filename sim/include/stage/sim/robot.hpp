// Robot motion models of the simulator (docs/simulator.md "Robot models"): a
// legged robot (2.5D, holonomic body-frame velocity and yaw rate, follows the
// floor, step-height limit, roll and pitch from a plane fitted to the floor
// under its footprint) and an aerial robot (3D velocity and yaw rate, tilting
// with its acceleration like a quadrotor). Both respond to commands as first-order lags (tau) with
// acceleration limits, and detect and record collisions with the ground
// truth. Pure: time is passed in. Construction may throw; update() is
// noexcept, allocates nothing and returns a status.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/core/time.hpp"
#include "stage/sim/lidar_sim.hpp"
#include "stage/sim/world.hpp"

namespace stage::sim {

enum class MoveStatus : std::uint8_t {
  kOk = 0,
  kBlocked,     ///< the move was refused (collision, step too high, drop); recorded
  kBadCommand,  ///< a NaN / infinite command was replaced by zero (counted)
};

enum class CollisionKind : std::uint8_t {
  kBody,  ///< the body volume would intersect occupied voxels
  kStep,  ///< legged: the floor ahead rises more than the step-height limit
          ///< (an obstacle below the top of the body)
  kDrop,  ///< legged: no floor within max_drop_m below
};

/// A recorded collision: when, where the robot was, and what it hit.
struct CollisionRecord {
  core::Time time{};
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  CollisionKind kind = CollisionKind::kBody;
};

/// Robot state: position of the base (legged: on the floor), attitude as
/// Z-Y-X Euler angles (R = Rz(yaw) Ry(pitch) Rx(roll); body x forward, y
/// left, z up, as ROS REP 103), velocity in the heading (yaw) frame.
struct RobotState {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
  double roll_rad = 0.0;   ///< about body x; positive: left side up
  double pitch_rad = 0.0;  ///< about body y; positive: nose down
  Eigen::Vector3d body_velocity_mps = Eigen::Vector3d::Zero();  ///< x forward, y left, z up
  double yaw_rate_rps = 0.0;
};

struct LeggedOptions {
  double tau_s = 0.2;              ///< velocity time constant
  double max_accel_mps2 = 3.0;     ///< per axis
  double max_yaw_accel_rps2 = 6.0;
  double radius_m = 0.3;           ///< body cylinder radius
  double body_height_m = 0.6;      ///< body cylinder top above the floor
  double step_height_m = 0.25;     ///< highest step it climbs
  double max_drop_m = 0.6;         ///< deepest step down it takes
  double max_dt_s = 0.1;           ///< longer update gaps are clamped
  std::size_t collision_capacity = 4096;
  /// Half edge of the square footprint whose floor heights give roll and
  /// pitch (a 7 x 7 grid of samples, least-squares plane) [m].
  double footprint_half_m = 0.3;
  /// Roll and pitch follow the fitted plane through a first-order lag (the
  /// body does not jump on a step edge; it also averages the voxel steps of
  /// the ground truth) [s]; 0: no lag.
  double attitude_tau_s = 0.1;
};

struct AerialOptions {
  double tau_s = 0.3;
  double max_accel_mps2 = 4.0;
  double max_yaw_accel_rps2 = 6.0;
  double radius_m = 0.3;  ///< collision sphere
  double max_dt_s = 0.1;
  std::size_t collision_capacity = 4096;
  /// Tilt follows the acceleration (pitch = atan(a_forward / g), roll =
  /// -atan(a_left / g)) through a first-order lag with this time constant [s].
  double tilt_tau_s = 0.1;
  double max_tilt_rad = 0.6;  ///< roll and pitch are limited to +/- this
};

void read_config(core::config::Node& node, LeggedOptions& out);
void read_config(core::config::Node& node, AerialOptions& out);

/// Commands: body-frame velocity [m/s] (legged ignores z) and yaw rate [rad/s].
struct VelocityCommand {
  double vx_mps = 0.0;
  double vy_mps = 0.0;
  double vz_mps = 0.0;
  double yaw_rate_rps = 0.0;
};

/// A blocked move farther than this from the last recorded collision is a
/// new contact [m].
inline constexpr double kContactSeparationM = 0.1;

/// Shared lag, limits and collision record.
class RobotBase {
 public:
  const RobotState& state() const noexcept { return state_; }
  const std::vector<CollisionRecord>& collisions() const noexcept { return collisions_; }
  /// Collisions not recorded because the record was full.
  std::size_t collisions_dropped() const noexcept { return dropped_; }
  std::size_t bad_commands() const noexcept { return bad_commands_; }
  /// Full 6-DoF pose of the base, R = Rz(yaw) Ry(pitch) Rx(roll), for the
  /// lidar and depth simulators (compose with the mount).
  Pose pose() const noexcept;

 protected:
  RobotBase(const RobotState& initial, core::Time start, std::size_t capacity);
  /// dt [s] since the last update (clamped to [0, max_dt]); sanitises the command.
  double advance_time(core::Time now, double max_dt_s) noexcept;
  bool sanitise(VelocityCommand& cmd) noexcept;
  void respond(const VelocityCommand& cmd, double dt, double tau_s, double max_accel,
               double max_yaw_accel) noexcept;
  void record(core::Time now, CollisionKind kind) noexcept;
  /// After a successful move: ends the contact once the robot left the spot.
  void moved() noexcept;

  RobotState state_;
  core::Time last_{};
  std::vector<CollisionRecord> collisions_;
  std::size_t capacity_ = 0;
  std::size_t dropped_ = 0;
  std::size_t bad_commands_ = 0;
  bool was_blocked_ = false;
  Eigen::Vector3d contact_position_m_ = Eigen::Vector3d::Zero();
};

class LeggedRobot final : public RobotBase {
 public:
  /// Starts on the floor below `start.position_m` when there is one.
  LeggedRobot(const LeggedOptions& options, const RobotState& start, core::Time t0,
              const World& world);
  MoveStatus update(core::Time now, const VelocityCommand& cmd, const World& world) noexcept;
  const LeggedOptions& options() const noexcept { return options_; }

 private:
  /// Roll and pitch from the floor under the footprint at the current pose,
  /// reached through the attitude lag over dt (dt 0: at once).
  void attitude_from_floor(const World& world, double dt) noexcept;

  LeggedOptions options_;
};

class AerialRobot final : public RobotBase {
 public:
  AerialRobot(const AerialOptions& options, const RobotState& start, core::Time t0);
  MoveStatus update(core::Time now, const VelocityCommand& cmd, const World& world) noexcept;
  const AerialOptions& options() const noexcept { return options_; }

 private:
  /// Roll and pitch from the horizontal acceleration of the last dt.
  void tilt(double dt) noexcept;

  AerialOptions options_;
  Eigen::Vector2d prev_velocity_{Eigen::Vector2d::Zero()};  ///< heading-frame vx, vy
};

}  // namespace stage::sim
