// NMPC path tracker, real-time-iteration SQP: see nmpc_tracker.hpp.
#include "stage/control/nmpc_tracker.hpp"

#include <algorithm>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace stage::control {
namespace {

void require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("NmpcTracker: ") + what);
}

}  // namespace

template <class Model, int NMAX>
NmpcTracker<Model, NMAX>::NmpcTracker(const ControlConfig& c) {
  validate(c);
  require(c.horizon_steps >= 2 && c.horizon_steps <= NMAX, "horizon_steps out of range");
  n_ = c.horizon_steps;
  dt_ = c.step_s;
  sqp_iterations_ = c.solver.sqp_iterations;
  qp_settings_.max_iterations = c.solver.qp_max_iterations;
  qp_settings_.eps_abs = c.solver.qp_tolerance;
  qp_settings_.eps_rel = 10.0 * c.solver.qp_tolerance;
  qp_settings_.rho = c.solver.qp_rho;
  const double period_s = 1.0 / c.rate_hz;
  const auto& w = c.weights;
  const auto& l = c.limits;
  q_.setConstant(w.position);
  q_(Model::kYawIndex) = w.yaw;
  qf_ = w.terminal_scale * q_;
  r_weight_.setConstant(w.velocity);
  r_weight_(NU - 1) = w.yaw_rate;
  rd_weight_.setConstant(w.velocity_change);
  rd_weight_(NU - 1) = w.yaw_rate_change;
  u_hi_.setConstant(l.v_max_mps);
  if constexpr (NU == 4) u_hi_(2) = l.vz_max_mps;
  u_hi_(NU - 1) = l.yaw_rate_max_radps;
  u_lo_ = -u_hi_;
  Input rate_per_s;
  rate_per_s.setConstant(l.a_max_mps2);
  rate_per_s(NU - 1) = l.yaw_acc_max_radps2;
  r0_ = rate_per_s * period_s;
  a_max_mps2_ = l.a_max_mps2;
  r_ = rate_per_s * dt_;
  for (auto& u : u_bar_) u.setZero();
  for (auto& x : x_bar_) x.setZero();
}

template <class Model, int NMAX>
void NmpcTracker<Model, NMAX>::rollout(const State& x0, const InputTrajectory& u,
                                       StateTrajectory& x) const noexcept {
  x[0] = x0;
  for (int k = 0; k < n_; ++k) Model::step(x[k], u[k], dt_, x[k + 1]);
}

template <class Model, int NMAX>
double NmpcTracker<Model, NMAX>::cost(const State& x0, const Input& u_prev, const Reference& ref,
                                      const InputTrajectory& u) const noexcept {
  State x = x0, xn;
  double j = 0.0;
  for (int k = 0; k < n_; ++k) {
    Model::step(x, u[k], dt_, xn);
    x = xn;
    const State e = x - ref.x[k + 1];
    j += e.dot((k + 1 == n_ ? qf_ : q_).cwiseProduct(e));
    const Input eu = u[k] - ref.u[k];
    j += eu.dot(r_weight_.cwiseProduct(eu));
    const Input du = u[k] - (k == 0 ? u_prev : u[k - 1]);
    j += du.dot(rd_weight_.cwiseProduct(du));
  }
  return 0.5 * j;
}

template <class Model, int NMAX>
bool NmpcTracker<Model, NMAX>::feasible(const Input& u_prev, const InputTrajectory& u,
                                        double tol) const noexcept {
  for (int k = 0; k < n_; ++k) {
    if (!u[k].allFinite()) return false;
    if ((u[k] - u_hi_).maxCoeff() > tol || (u_lo_ - u[k]).maxCoeff() > tol) return false;
    const Input du = u[k] - (k == 0 ? u_prev : u[k - 1]);
    const Input& r = k == 0 ? r0_ : r_;
    if ((du.cwiseAbs() - r).maxCoeff() > tol) return false;
  }
  return true;
}

template <class Model, int NMAX>
void NmpcTracker<Model, NMAX>::clip(const Input& u_prev, InputTrajectory& u) const noexcept {
  for (int k = 0; k < n_; ++k) {
    const Input& prev = k == 0 ? u_prev : u[k - 1];
    const Input& r = k == 0 ? r0_ : r_;
    u[k] = u[k].cwiseMax(u_lo_).cwiseMin(u_hi_).cwiseMax(prev - r).cwiseMin(prev + r);
  }
}

template <class Model, int NMAX>
void NmpcTracker<Model, NMAX>::shift(double steps) noexcept {
  if (!warm_ || !(steps > 0.0)) return;
  for (int k = 0; k < n_; ++k) {
    const double pos = std::min(static_cast<double>(n_ - 1), k + steps);
    const int i = static_cast<int>(pos);
    const int i1 = std::min(n_ - 1, i + 1);
    const double f = pos - i;
    u_bar_[k] = (1.0 - f) * u_bar_[i] + f * u_bar_[i1];
  }
}

template <class Model, int NMAX>
void NmpcTracker<Model, NMAX>::condense(const Input& u_prev, const Reference& ref) noexcept {
  const int n = n_;
  for (int k = 0; k < n; ++k) Model::linearize(x_bar_[k], u_bar_[k], dt_, a_[k], b_[k]);
  for (int k = 0; k < n; ++k) {
    g_[k][k] = b_[k];
    for (int j = 0; j < k; ++j) g_[k][j].noalias() = a_[k] * g_[k - 1][j];
    const State& qk = k + 1 == n ? qf_ : q_;
    e_[k] = qk.cwiseProduct(x_bar_[k + 1] - ref.x[k + 1]);
  }
  auto& h = qp_.h;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i <= j; ++i) {
      Eigen::Matrix<double, NU, NU> blk = Eigen::Matrix<double, NU, NU>::Zero();
      for (int k = j; k < n; ++k) {
        const State& qk = k + 1 == n ? qf_ : q_;
        blk.noalias() += g_[k][i].transpose() * qk.asDiagonal() * g_[k][j];
      }
      h.template block<NU, NU>(i * NU, j * NU) = blk;
      if (i != j) h.template block<NU, NU>(j * NU, i * NU) = blk.transpose();
    }
  }
  for (int k = 0; k < n; ++k) {
    const double rd_count = k + 1 < n ? 2.0 : 1.0;
    for (int c = 0; c < NU; ++c) {
      const int idx = k * NU + c;
      h(idx, idx) += r_weight_(c) + rd_count * rd_weight_(c);
      if (k + 1 < n) {
        h(idx, idx + NU) -= rd_weight_(c);
        h(idx + NU, idx) -= rd_weight_(c);
      }
    }
    Input gk = Input::Zero();
    for (int m = k; m < n; ++m) gk.noalias() += g_[m][k].transpose() * e_[m];
    gk += r_weight_.cwiseProduct(u_bar_[k] - ref.u[k]);
    const Input d = u_bar_[k] - (k == 0 ? u_prev : u_bar_[k - 1]);
    gk += rd_weight_.cwiseProduct(d);
    if (k + 1 < n) gk -= rd_weight_.cwiseProduct(u_bar_[k + 1] - u_bar_[k]);
    qp_.g.template segment<NU>(k * NU) = gk;
    qp_.lb.template segment<NU>(k * NU) = u_lo_ - u_bar_[k];
    qp_.ub.template segment<NU>(k * NU) = u_hi_ - u_bar_[k];
    const Input& r = k == 0 ? r0_ : r_;
    qp_.dlb.template segment<NU>(k * NU) = -r - d;
    qp_.dub.template segment<NU>(k * NU) = r - d;
  }
}

template <class Model, int NMAX>
NmpcSolveInfo NmpcTracker<Model, NMAX>::solve(const State& x0, const Input& u_prev,
                                              const Reference& ref) noexcept {
  NmpcSolveInfo info;
  bool finite = x0.allFinite() && u_prev.allFinite();
  for (int k = 0; k < n_ && finite; ++k) finite = ref.x[k + 1].allFinite() && ref.u[k].allFinite();
  if (!finite) {
    info.status = NmpcStatus::kInvalidInput;
    return info;
  }
  if (!warm_) {
    for (int k = 0; k < n_; ++k) u_bar_[k] = ref.u[k];
    warm_ = true;
  }
  for (int k = 0; k < n_; ++k)
    if (!u_bar_[k].allFinite()) u_bar_[k] = ref.u[k];
  clip(u_prev, u_bar_);
  rollout(x0, u_bar_, x_bar_);
  double j0 = cost(x0, u_prev, ref, u_bar_);
  info.cost_initial = j0;
  bool all_converged = true;
  for (int it = 0; it < sqp_iterations_; ++it) {
    condense(u_prev, ref);
    const QpStatus qs = qp_.solve(n_, qp_settings_);
    info.qp_iterations += qp_.iterations();
    info.sqp_iterations = it + 1;
    if (qs == QpStatus::kNumericalError) {
      qp_.reset();
      info.status = NmpcStatus::kNumericalError;
      info.cost_final = j0;
      return info;
    }
    if (qs == QpStatus::kMaxIterations) all_converged = false;
    auto& z = qp_.solution();
    qp_.clip_feasible(z, n_);
    bool accepted = false;
    double alpha = 1.0, step_norm = 0.0;
    for (int ls = 0; ls < 5 && !accepted; ++ls, alpha *= 0.5) {
      for (int k = 0; k < n_; ++k) u_try_[k] = u_bar_[k] + alpha * z.template segment<NU>(k * NU);
      const double j = cost(x0, u_prev, ref, u_try_);
      if (j <= j0) {
        accepted = true;
        j0 = j;
        step_norm = alpha * z.head(n_ * NU).cwiseAbs().maxCoeff();
      }
    }
    if (!accepted) break;
    u_bar_ = u_try_;
    rollout(x0, u_bar_, x_bar_);
    if (step_norm < 1e-7) break;
  }
  info.cost_final = j0;
  info.status = all_converged ? NmpcStatus::kOk : NmpcStatus::kQpNotConverged;
  return info;
}

template <class Model, int NMAX>
bool NmpcTracker<Model, NMAX>::build_reference(PathReference& path, const State& x0, Reference& ref,
                                               double& cross_track_m, double speed_mps) const noexcept {
  cross_track_m = 0.0;
  if (!path.valid() || !x0.allFinite()) return false;
  constexpr int kYaw = Model::kYawIndex;
  const Eigen::Vector3d p0(x0(0), x0(1), Model::kPositionDims == 3 ? x0(2) : 0.0);
  double s = path.project(p0, cross_track_m);
  const double len = path.length_m();
  double yaw_prev = x0(kYaw);
  // The heading turns towards the path's no faster than the base can while
  // it keeps its track (see the header): at speed v a turn rate w takes
  // v x w of body-frame acceleration to hold the velocity's direction; the
  // reference spends at most half of a_max_mps2 on it.
  const double v = std::isfinite(speed_mps) ? std::abs(speed_mps) : 0.0;
  const double yaw_rate_max = u_hi_(NU - 1);
  const double turn_rate = v > 1e-6 ? std::min(yaw_rate_max, 0.5 * a_max_mps2_ / v) : yaw_rate_max;
  const double max_turn = turn_rate * dt_;
  auto fill = [&](int k, double sk) {
    const Eigen::Vector3d p = path.point_at(sk);
    State& xr = ref.x[k];
    for (int d = 0; d < Model::kPositionDims; ++d) xr(d) = p(d);
    double yaw = yaw_prev;  // k = 0: x0's own heading, where the turn starts
    if (k > 0 && path.yaw_at(sk, yaw)) {
      yaw = yaw_prev + std::clamp(wrap_angle(yaw - yaw_prev), -max_turn, max_turn);
    } else {
      yaw = yaw_prev;
    }
    xr(kYaw) = yaw;
    yaw_prev = yaw;
  };
  fill(0, s);
  for (int k = 0; k < n_; ++k) {
    const double v0 = path.speed_at(s);
    const double v_mid = path.speed_at(std::min(len, s + 0.5 * v0 * dt_));
    s = std::min(len, s + v_mid * dt_);
    fill(k + 1, s);
  }
  for (int k = 0; k < n_; ++k) {
    const State& a = ref.x[k];
    const State& b = ref.x[k + 1];
    const double yaw_mid = 0.5 * (a(kYaw) + b(kYaw));
    const double c = std::cos(yaw_mid), sn = std::sin(yaw_mid);
    const double wx = (b(0) - a(0)) / dt_, wy = (b(1) - a(1)) / dt_;
    Input u;
    u(0) = c * wx + sn * wy;
    u(1) = -sn * wx + c * wy;
    if constexpr (NU == 4) u(2) = (b(2) - a(2)) / dt_;
    u(NU - 1) = (b(kYaw) - a(kYaw)) / dt_;
    ref.u[k] = u.cwiseMax(u_lo_).cwiseMin(u_hi_);
  }
  return true;
}

template class NmpcTracker<LeggedModel>;
template class NmpcTracker<AerialModel>;

}  // namespace stage::control
