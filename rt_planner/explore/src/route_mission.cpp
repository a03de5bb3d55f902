// The route mission (mission state machine, first mode; STAGE step 11
// ExecutePathSegment): see stage/explore/route_mission.hpp.
#include "stage/explore/route_mission.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

namespace stage::explore {
namespace {

using core::config::Node;
using core::config::Range;

constexpr double kEps_m = 1e-6;

bool finite(const Eigen::Vector3d& p) noexcept {
  return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z());
}

}  // namespace

std::string_view to_string(MissionState state) noexcept {
  switch (state) {
    case MissionState::kIdle: return "idle";
    case MissionState::kRunning: return "running";
    case MissionState::kComplete: return "complete";
    case MissionState::kAborted: return "aborted";
    case MissionState::kLocalExhausted: return "local_exhausted";
    case MissionState::kExploring: return "exploring";
    case MissionState::kRepositioning: return "repositioning";
    case MissionState::kReplanning: return "replanning";
    case MissionState::kReturningHome: return "returning_home";
    case MissionState::kStopped: return "stopped";
  }
  return "idle";
}

std::string_view to_string(StopReason reason) noexcept {
  switch (reason) {
    case StopReason::kNone: return "none";
    case StopReason::kHomeUnreachable: return "home_unreachable";
  }
  return "none";
}

void read_config(Node& node, RouteMissionOptions& out) {
  node.get("goal_tolerance_m", out.goal_tolerance_m, Range<double>{0.02, 5.0});
  node.get("pass_radius_m", out.pass_radius_m, Range<double>{0.02, 20.0});
  node.get("window_waypoints", out.window_waypoints,
           Range<std::size_t>{2, control::PathSegment::kMaxWaypoints});
  node.get_ms("restamp_period_ms", out.restamp_period, Range<double>{10.0, 1000.0});
  node.get_s("stall_timeout_s", out.stall_timeout, Range<double>{0.0, 86400.0});
  if (out.pass_radius_m < out.goal_tolerance_m) {
    node.error("pass_radius_m", "must be at least goal_tolerance_m (" +
                                    std::to_string(out.goal_tolerance_m) + ")");
  }
}

void validate(const RouteMissionOptions& o) {
  const auto fail = [](const std::string& m) { throw std::invalid_argument("RouteMission: " + m); };
  if (!(o.goal_tolerance_m >= 0.02 && o.goal_tolerance_m <= 5.0)) fail("goal_tolerance_m must be in [0.02, 5]");
  if (!(o.pass_radius_m >= o.goal_tolerance_m && o.pass_radius_m <= 20.0)) {
    fail("pass_radius_m must be in [goal_tolerance_m, 20]");
  }
  if (o.window_waypoints < 2 || o.window_waypoints > control::PathSegment::kMaxWaypoints) {
    fail("window_waypoints must be in [2, 64]");
  }
  if (o.restamp_period < core::from_ms(10.0) || o.restamp_period > core::from_ms(1000.0)) {
    fail("restamp_period must be in [10, 1000] ms");
  }
  if (o.stall_timeout < core::Duration::zero()) fail("stall_timeout must not be negative");
}

RouteMission::RouteMission(Route route, RouteMissionOptions options)
    : route_(std::move(route)), options_(options) {
  validate(options_);
  const std::size_t n = route_.waypoints.size();
  if (n == 0) throw std::invalid_argument("RouteMission: the route has no waypoint");
  if (route_.speed_limit_mps && !(*route_.speed_limit_mps > 0.0)) {
    throw std::invalid_argument("RouteMission: speed_limit_mps must be positive");
  }
  points_.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const RouteWaypoint& w = route_.waypoints[i];
    if (!finite(w.position_m) || (w.has_yaw && !std::isfinite(w.yaw_rad))) {
      throw std::invalid_argument("RouteMission: waypoint " + std::to_string(i) + " is not finite");
    }
    points_.push_back(checked(w.position_m));
    if (i > 0 && (points_[i] - points_[i - 1]).norm() < kEps_m) {
      throw std::invalid_argument("RouteMission: waypoint " + std::to_string(i) +
                                  " is at the same place as waypoint " + std::to_string(i - 1) +
                                  (options_.planar ? " in x, y (a legged robot's route is planar)" : ""));
    }
  }
  suffix_m_.assign(n, 0.0);
  for (std::size_t i = n - 1; i-- > 0;) {
    suffix_m_[i] = suffix_m_[i + 1] + (points_[i + 1] - points_[i]).norm();
  }
}

Eigen::Vector3d RouteMission::checked(const Eigen::Vector3d& p) const noexcept {
  return options_.planar ? Eigen::Vector3d(p.x(), p.y(), 0.0) : p;
}

bool RouteMission::passed(std::size_t i, const Eigen::Vector3d& p) const noexcept {
  const Eigen::Vector3d& w = points_[i];
  const Eigen::Vector3d prev = i == 0 ? checked(start_) : points_[i - 1];
  const Eigen::Vector3d a = w - prev;
  const Eigen::Vector3d b = points_[i + 1] - w;
  const double lb = b.norm();
  if (lb < kEps_m) return false;
  const double la = a.norm();
  const Eigen::Vector3d normal = la > kEps_m ? Eigen::Vector3d(a / la + b / lb) : Eigen::Vector3d(b / lb);
  if (normal.norm() < 1e-6) return false;  // a U-turn: only the tolerance counts
  const Eigen::Vector3d d = p - w;
  return d.dot(normal) > 0.0 && d.norm() <= options_.pass_radius_m;
}

bool RouteMission::cusp(std::size_t i) const noexcept {
  const std::size_t n = points_.size();
  if (i == 0 || i + 1 >= n) return false;
  const Eigen::Vector3d a = points_[i] - points_[i - 1];
  const Eigen::Vector3d b = points_[i + 1] - points_[i];
  const double la = a.norm();
  const double lb = b.norm();
  if (la < kEps_m || lb < kEps_m) return false;
  static const double kCosCusp = std::cos(kCuspTurnDeg * M_PI / 180.0);
  return a.dot(b) < kCosCusp * la * lb;
}

void RouteMission::advance(const Eigen::Vector3d& p) noexcept {
  const std::size_t n = points_.size();
  while (next_ < n) {
    const double d = (p - points_[next_]).norm();
    if (next_ + 1 == n) {
      if (d <= options_.goal_tolerance_m) {
        next_ = n;
        state_ = MissionState::kComplete;
      }
      return;
    }
    // A cusp counts only within the tolerance: the robot must get there
    // before the route turns back.
    if (d <= options_.goal_tolerance_m || (!cusp(next_) && passed(next_, p))) {
      ++next_;
    } else {
      return;
    }
  }
}

std::size_t RouteMission::window_first() const noexcept {
  const std::size_t n = route_.waypoints.size();
  if (next_ >= n) {
    // Complete: the window ends at the last waypoint.
    return n + 1 > options_.window_waypoints ? n + 1 - options_.window_waypoints : 0;
  }
  // The leg the robot is on: from the waypoint before the last one reached
  // (reached within the tolerance, the robot may still be short of it).
  return next_ == 0 ? 0 : next_ - 1;
}

bool RouteMission::build_window(core::Time now) noexcept {
  const std::size_t n = route_.waypoints.size();
  const std::size_t first = window_first();
  if (segment_.count > 0 && first == window_first_ && !hold_written_) return false;  // same window
  window_first_ = first;
  hold_written_ = false;
  control::PathSegment& s = segment_;
  s.id = s.id + 1 == 0 ? 1 : s.id + 1;
  s.stamp = now;
  s.count = 0;
  const auto push = [&s](const Eigen::Vector3d& pos, bool has_yaw, double yaw_rad) {
    control::Waypoint& w = s.waypoints[s.count++];
    w.x_m = pos.x();
    w.y_m = pos.y();
    w.z_m = pos.z();
    w.has_yaw = has_yaw;
    w.yaw_rad = has_yaw ? yaw_rad : 0.0;
  };
  // The anchor (start of the leg the robot is on) is left out when the route
  // turns back at the first waypoint of the window: the segment starts at
  // the cusp the robot has just reached.
  if (first == 0) {
    push(start_, false, 0.0);
  } else if (!cusp(first)) {
    const RouteWaypoint& a = route_.waypoints[first - 1];
    push(a.position_m, a.has_yaw, a.yaw_rad);
  }
  std::size_t i = first;
  for (; i < n && s.count < options_.window_waypoints; ++i) {
    const RouteWaypoint& w = route_.waypoints[i];
    push(w.position_m, w.has_yaw, w.yaw_rad);
    if (i > first && cusp(i)) {  // ends at the next cusp
      ++i;
      break;
    }
  }
  window_end_ = i;
  ++segments_issued_;
  return true;
}

void RouteMission::build_hold(core::Time now, const Eigen::Vector3d& p) noexcept {
  control::PathSegment& s = segment_;
  s.id = s.id + 1 == 0 ? 1 : s.id + 1;
  s.stamp = now;
  s.count = 1;
  s.waypoints[0] = control::Waypoint{p.x(), p.y(), p.z(), 0.0, false};
  hold_written_ = true;
  ++segments_issued_;
}

void RouteMission::abort() noexcept {
  if (state_ == MissionState::kIdle || state_ == MissionState::kRunning) {
    state_ = MissionState::kAborted;
    hold_pending_ = true;
  }
}

double RouteMission::remaining_m() const noexcept {
  const std::size_t n = points_.size();
  if (next_ >= n) return 0.0;
  if (!have_position_) return suffix_m_.front();
  return (last_p_ - points_[next_]).norm() + suffix_m_[next_];
}

bool RouteMission::update(core::Time now, const Eigen::Vector3d& robot_position_m,
                          control::PathSegment& segment) noexcept {
  if (!finite(robot_position_m)) {
    ++bad_positions_;
    return false;
  }
  const Eigen::Vector3d p = checked(robot_position_m);
  last_p_ = p;
  have_position_ = true;
  bool new_segment = false;
  switch (state_) {
    case MissionState::kIdle: {
      start_ = robot_position_m;
      state_ = MissionState::kRunning;
      advance(p);
      new_segment = build_window(now);
      best_remaining_m_ = remaining_m();
      best_time_ = now;
      break;
    }
    case MissionState::kRunning: {
      const std::size_t before = next_;
      advance(p);
      if (next_ != before) {
        // Once complete, a window that already ends at the goal stays as it is.
        const std::size_t n = points_.size();
        const bool ends_at_goal = window_end_ == n;
        if (state_ != MissionState::kComplete || !ends_at_goal) new_segment = build_window(now);
      }
      if (state_ == MissionState::kRunning) {
        const double rem = remaining_m();
        if (rem < best_remaining_m_ - options_.goal_tolerance_m || next_ != before) {
          best_remaining_m_ = rem;
          best_time_ = now;
        } else if (options_.stall_timeout > core::Duration::zero() &&
                   now - best_time_ >= options_.stall_timeout) {
          abort();
        }
      }
      break;
    }
    case MissionState::kComplete:
    case MissionState::kAborted:
    case MissionState::kLocalExhausted:  // not states of the route mission
    case MissionState::kExploring:
    case MissionState::kRepositioning:
    case MissionState::kReplanning:
    case MissionState::kReturningHome:
    case MissionState::kStopped:
      break;
  }
  if (state_ == MissionState::kAborted && hold_pending_) {
    hold_pending_ = false;
    build_hold(now, robot_position_m);
    new_segment = true;
  }
  if (new_segment || now - segment_.stamp >= options_.restamp_period || now < segment_.stamp) {
    segment_.stamp = now;
    segment = segment_;
    return true;
  }
  return false;
}

}  // namespace stage::explore
