// Legged and aerial robot models (robot.hpp; docs/simulator.md "Robot models").
#include "stage/sim/robot.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace stage::sim {
namespace {

double lag(double v, double target, double dt, double tau, double max_accel) noexcept {
  const double alpha = tau > 0.0 ? 1.0 - std::exp(-dt / tau) : 1.0;
  const double dv = std::clamp((target - v) * alpha, -max_accel * dt, max_accel * dt);
  return v + dv;
}

void check_positive(double v, const char* name) {
  if (!(v > 0.0) || !std::isfinite(v)) {
    throw std::invalid_argument(std::string("robot: ") + name + " must be positive");
  }
}

}  // namespace

void read_config(core::config::Node& node, LeggedOptions& out) {
  node.get("tau_s", out.tau_s, {0.001, 10.0});
  node.get("max_accel_mps2", out.max_accel_mps2, {0.01, 100.0});
  node.get("max_yaw_accel_rps2", out.max_yaw_accel_rps2, {0.01, 100.0});
  node.get("radius_m", out.radius_m, {0.05, 3.0});
  node.get("body_height_m", out.body_height_m, {0.1, 3.0});
  node.get("step_height_m", out.step_height_m, {0.0, 1.0});
  node.get("max_drop_m", out.max_drop_m, {0.0, 5.0});
  node.get("max_dt_s", out.max_dt_s, {0.001, 1.0});
  node.get("collision_capacity", out.collision_capacity, {1, 1'000'000});
  node.get("footprint_half_m", out.footprint_half_m, {0.01, 3.0});
  node.get("attitude_tau_s", out.attitude_tau_s, {0.0, 10.0});
}

void read_config(core::config::Node& node, AerialOptions& out) {
  node.get("tau_s", out.tau_s, {0.001, 10.0});
  node.get("max_accel_mps2", out.max_accel_mps2, {0.01, 100.0});
  node.get("max_yaw_accel_rps2", out.max_yaw_accel_rps2, {0.01, 100.0});
  node.get("radius_m", out.radius_m, {0.05, 3.0});
  node.get("max_dt_s", out.max_dt_s, {0.001, 1.0});
  node.get("collision_capacity", out.collision_capacity, {1, 1'000'000});
  node.get("tilt_tau_s", out.tilt_tau_s, {0.0, 10.0});
  node.get("max_tilt_rad", out.max_tilt_rad, {0.0, 1.5});
}

RobotBase::RobotBase(const RobotState& initial, core::Time start, std::size_t capacity)
    : state_(initial), last_(start), capacity_(capacity) {
  collisions_.reserve(capacity);
}

Pose RobotBase::pose() const noexcept {
  Pose p;
  p.position_m = state_.position_m;
  p.orientation = Eigen::AngleAxisd(state_.yaw_rad, Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(state_.pitch_rad, Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(state_.roll_rad, Eigen::Vector3d::UnitX());
  return p;
}

double RobotBase::advance_time(core::Time now, double max_dt_s) noexcept {
  const double dt = core::to_seconds(now - last_);
  if (now > last_) last_ = now;
  return std::clamp(dt, 0.0, max_dt_s);
}

bool RobotBase::sanitise(VelocityCommand& cmd) noexcept {
  const bool ok = std::isfinite(cmd.vx_mps) && std::isfinite(cmd.vy_mps) &&
                  std::isfinite(cmd.vz_mps) && std::isfinite(cmd.yaw_rate_rps);
  if (!ok) {
    cmd = VelocityCommand{};
    ++bad_commands_;
  }
  return ok;
}

void RobotBase::respond(const VelocityCommand& cmd, double dt, double tau_s, double max_accel,
                        double max_yaw_accel) noexcept {
  Eigen::Vector3d& v = state_.body_velocity_mps;
  v.x() = lag(v.x(), cmd.vx_mps, dt, tau_s, max_accel);
  v.y() = lag(v.y(), cmd.vy_mps, dt, tau_s, max_accel);
  v.z() = lag(v.z(), cmd.vz_mps, dt, tau_s, max_accel);
  state_.yaw_rate_rps = lag(state_.yaw_rate_rps, cmd.yaw_rate_rps, dt, tau_s, max_yaw_accel);
}

void RobotBase::moved() noexcept {
  if (was_blocked_ && (state_.position_m - contact_position_m_).norm() >= kContactSeparationM) {
    was_blocked_ = false;
  }
}

void RobotBase::record(core::Time now, CollisionKind kind) noexcept {
  // One record per contact, not per cycle: pressing on (creeping closer while
  // blocked) stays the same contact until the robot has left the spot.
  if (was_blocked_) return;
  was_blocked_ = true;
  contact_position_m_ = state_.position_m;
  if (collisions_.size() >= capacity_) {
    ++dropped_;
    return;
  }
  collisions_.push_back(CollisionRecord{now, state_.position_m, kind});
}

LeggedRobot::LeggedRobot(const LeggedOptions& options, const RobotState& start, core::Time t0,
                         const World& world)
    : RobotBase(start, t0, options.collision_capacity), options_(options) {
  check_positive(options.tau_s, "tau_s");
  check_positive(options.max_accel_mps2, "max_accel_mps2");
  check_positive(options.max_yaw_accel_rps2, "max_yaw_accel_rps2");
  check_positive(options.radius_m, "radius_m");
  check_positive(options.body_height_m, "body_height_m");
  check_positive(options.max_dt_s, "max_dt_s");
  check_positive(options.footprint_half_m, "footprint_half_m");
  if (options.step_height_m < 0.0 || options.max_drop_m < 0.0 || !(options.attitude_tau_s >= 0.0)) {
    throw std::invalid_argument("robot: step_height_m, max_drop_m and attitude_tau_s must be >= 0");
  }
  const Eigen::Vector3d& p = start.position_m;
  if (const auto g = world.ground_height(p.x(), p.y(), p.z() + options.step_height_m,
                                         options.step_height_m + 2.0)) {
    state_.position_m.z() = *g;
  }
  attitude_from_floor(world, 0.0);
}

void LeggedRobot::attitude_from_floor(const World& world, double dt) noexcept {
  // Least-squares plane z = c + a u + b v over a 7 x 7 grid of floor heights
  // under the footprint (u forward, v left along the heading). Samples with
  // no floor, or farther than one step from the floor under the base (a wall,
  // a drop), are left out. On that plane (Z-Y-X angles): the body x axis
  // (cos p, 0, -sin p) gives pitch = -atan(a), the body y axis
  // (sin p sin r, cos r, cos p sin r) gives roll = atan(b cos p).
  constexpr int kHalf = 3;
  const double h = options_.footprint_half_m;
  const double step = options_.step_height_m;
  const double c = std::cos(state_.yaw_rad);
  const double s = std::sin(state_.yaw_rad);
  const Eigen::Vector3d& p = state_.position_m;
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atz = Eigen::Vector3d::Zero();
  for (int i = -kHalf; i <= kHalf; ++i) {
    for (int j = -kHalf; j <= kHalf; ++j) {
      const double u = h * i / kHalf;
      const double v = h * j / kHalf;
      const auto g = world.ground_height(p.x() + c * u - s * v, p.y() + s * u + c * v,
                                         p.z() + step + 1e-6, 2.0 * step + 1e-6);
      if (!g || std::abs(*g - p.z()) > step + 1e-6) continue;
      const Eigen::Vector3d row(1.0, u, v);
      ata += row * row.transpose();
      atz += row * (*g - p.z());
    }
  }
  double pitch = 0.0;
  double roll = 0.0;
  // Too few samples across the footprint (e.g. on a narrow ledge): level.
  if (std::abs(ata.determinant()) >= 1e-9 * std::pow(h, 4)) {
    const Eigen::Vector3d cab = ata.ldlt().solve(atz);
    pitch = -std::atan(cab[1]);
    roll = std::atan(cab[2] * std::cos(pitch));
  }
  const double tau = options_.attitude_tau_s;
  const double alpha = dt > 0.0 && tau > 0.0 ? 1.0 - std::exp(-dt / tau) : 1.0;
  state_.pitch_rad += alpha * (pitch - state_.pitch_rad);
  state_.roll_rad += alpha * (roll - state_.roll_rad);
}

MoveStatus LeggedRobot::update(core::Time now, const VelocityCommand& command,
                               const World& world) noexcept {
  VelocityCommand cmd = command;
  cmd.vz_mps = 0.0;
  const bool ok = sanitise(cmd);
  const double dt = advance_time(now, options_.max_dt_s);
  if (dt <= 0.0) return ok ? MoveStatus::kOk : MoveStatus::kBadCommand;
  respond(cmd, dt, options_.tau_s, options_.max_accel_mps2, options_.max_yaw_accel_rps2);
  state_.body_velocity_mps.z() = 0.0;
  const double yaw_mid = state_.yaw_rad + 0.5 * state_.yaw_rate_rps * dt;
  const double c = std::cos(yaw_mid);
  const double s = std::sin(yaw_mid);
  const Eigen::Vector3d& v = state_.body_velocity_mps;
  const double x = state_.position_m.x() + (c * v.x() - s * v.y()) * dt;
  const double y = state_.position_m.y() + (s * v.x() + c * v.y()) * dt;
  const double z = state_.position_m.z();
  const double step = options_.step_height_m;
  // Floor under the new position: searched from one step above the current
  // floor down to max_drop below it.
  const auto g = world.ground_height(x, y, z + step + 1e-6, step + options_.max_drop_m + 1e-6);
  CollisionKind kind = CollisionKind::kBody;
  bool blocked = false;
  if (!g) {
    blocked = true;
    kind = CollisionKind::kDrop;
  } else if (*g - z > step + 1e-6) {
    blocked = true;
    kind = CollisionKind::kStep;
  } else if (world.cylinder_collides(Eigen::Vector3d(x, y, *g), options_.radius_m,
                                     step + 1e-3, options_.body_height_m)) {
    blocked = true;
    // An obstacle that does not reach the top of the body is a step.
    const double top_band = std::max(world.resolution_m(), 0.1);
    kind = world.cylinder_collides(Eigen::Vector3d(x, y, *g), options_.radius_m,
                                   options_.body_height_m - top_band, options_.body_height_m)
               ? CollisionKind::kBody
               : CollisionKind::kStep;
  }
  state_.yaw_rad = std::remainder(state_.yaw_rad + state_.yaw_rate_rps * dt, 2.0 * std::numbers::pi);
  if (blocked) {
    state_.body_velocity_mps.setZero();
    record(now, kind);
    attitude_from_floor(world, dt);  // the footprint may have turned
    return MoveStatus::kBlocked;
  }
  state_.position_m = Eigen::Vector3d(x, y, *g);
  attitude_from_floor(world, dt);
  moved();
  return ok ? MoveStatus::kOk : MoveStatus::kBadCommand;
}

AerialRobot::AerialRobot(const AerialOptions& options, const RobotState& start, core::Time t0)
    : RobotBase(start, t0, options.collision_capacity), options_(options) {
  check_positive(options.tau_s, "tau_s");
  check_positive(options.max_accel_mps2, "max_accel_mps2");
  check_positive(options.max_yaw_accel_rps2, "max_yaw_accel_rps2");
  check_positive(options.radius_m, "radius_m");
  check_positive(options.max_dt_s, "max_dt_s");
  if (!(options.tilt_tau_s >= 0.0) || !(options.max_tilt_rad >= 0.0)) {
    throw std::invalid_argument("robot: tilt_tau_s and max_tilt_rad must be >= 0");
  }
  prev_velocity_ = start.body_velocity_mps.head<2>();
}

void AerialRobot::tilt(double dt) noexcept {
  // Acceleration in the heading frame (d/dt of the body velocity plus the
  // turn of the frame); a quadrotor tilts its thrust into it: forward
  // acceleration pitches the nose down (positive pitch), leftward
  // acceleration rolls the left side down (negative roll).
  constexpr double kGravityMps2 = 9.80665;
  const Eigen::Vector3d& v = state_.body_velocity_mps;
  const double w = state_.yaw_rate_rps;
  const double ax = (v.x() - prev_velocity_.x()) / dt - w * v.y();
  const double ay = (v.y() - prev_velocity_.y()) / dt + w * v.x();
  prev_velocity_ = v.head<2>();
  const double lim = options_.max_tilt_rad;
  const double pitch = std::clamp(std::atan(ax / kGravityMps2), -lim, lim);
  const double roll = std::clamp(-std::atan(ay / kGravityMps2), -lim, lim);
  const double tau = options_.tilt_tau_s;
  const double alpha = tau > 0.0 ? 1.0 - std::exp(-dt / tau) : 1.0;
  state_.pitch_rad += alpha * (pitch - state_.pitch_rad);
  state_.roll_rad += alpha * (roll - state_.roll_rad);
}

MoveStatus AerialRobot::update(core::Time now, const VelocityCommand& command,
                               const World& world) noexcept {
  VelocityCommand cmd = command;
  const bool ok = sanitise(cmd);
  const double dt = advance_time(now, options_.max_dt_s);
  if (dt <= 0.0) return ok ? MoveStatus::kOk : MoveStatus::kBadCommand;
  respond(cmd, dt, options_.tau_s, options_.max_accel_mps2, options_.max_yaw_accel_rps2);
  tilt(dt);
  const double yaw_mid = state_.yaw_rad + 0.5 * state_.yaw_rate_rps * dt;
  const double c = std::cos(yaw_mid);
  const double s = std::sin(yaw_mid);
  const Eigen::Vector3d& v = state_.body_velocity_mps;
  const Eigen::Vector3d next =
      state_.position_m + Eigen::Vector3d(c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z()) * dt;
  state_.yaw_rad = std::remainder(state_.yaw_rad + state_.yaw_rate_rps * dt, 2.0 * std::numbers::pi);
  if (world.sphere_collides(next, options_.radius_m)) {
    state_.body_velocity_mps.setZero();
    prev_velocity_.setZero();  // the impact itself is not tilted into
    record(now, CollisionKind::kBody);
    return MoveStatus::kBlocked;
  }
  state_.position_m = next;
  moved();
  return ok ? MoveStatus::kOk : MoveStatus::kBadCommand;
}

}  // namespace stage::sim
