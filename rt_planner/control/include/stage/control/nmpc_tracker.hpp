// NMPC path tracker (STAGE step 11, ExecutePathSegment: the segment is
// tracked by a nonlinear MPC). Real-time-iteration SQP:
//  1. warm start: the previous input trajectory shifted by one tick (shift()),
//     made feasible by a forward clip;
//  2. linearise the model along the warm-started rollout, condense the
//     Gauss-Newton QP onto the inputs (dense, N*NU variables);
//  3. solve the QP under input bounds and rate (acceleration) limits with
//     ADMM (rate_qp.hpp), clip the step to exact feasibility;
//  4. backtracking line search on the nonlinear cost, so the returned cost is
//     never above the warm start's.
// Cost: 0.5 sum_k |x_k - xr_k|^2_Q (terminal Q scaled) + |u_k - ur_k|^2_R +
// |u_k - u_(k-1)|^2_Rd, with u_(-1) the last applied command. The first rate
// limit is over one control period (u_0 is applied for one tick only), the
// others over step_s.
// Fixed-size storage (templates on the model's dimensions and NMAX); the
// constructor validates and may throw; solve/shift/reset/build_reference are
// noexcept, allocate nothing and are real-time safe. Large object (hundreds
// of kB): construct it on the heap at configure time.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "stage/control/control_config.hpp"
#include "stage/control/models.hpp"
#include "stage/control/path_reference.hpp"
#include "stage/control/rate_qp.hpp"

namespace stage::control {

enum class NmpcStatus : std::uint8_t {
  kOk,              ///< QP converged, line search done
  kQpNotConverged,  ///< iteration cap reached; the result is feasible and not worse
  kInvalidInput,    ///< non-finite state, previous input or reference
  kNumericalError   ///< factorisation failed; no new command
};

struct NmpcSolveInfo {
  NmpcStatus status = NmpcStatus::kOk;
  int sqp_iterations = 0;
  int qp_iterations = 0;      ///< summed over SQP iterations
  double cost_initial = 0.0;  ///< cost of the (clipped) warm start
  double cost_final = 0.0;
};

template <class Model, int NMAX = kMaxHorizon>
class NmpcTracker {
 public:
  static constexpr int NX = Model::kStateDim;
  static constexpr int NU = Model::kInputDim;
  using State = typename Model::State;
  using Input = typename Model::Input;
  using InputTrajectory = std::array<Input, NMAX>;
  using StateTrajectory = std::array<State, NMAX + 1>;
  static_assert(Model::kYawIndex == NX - 1, "yaw is the last state");

  /// Reference over the horizon: x[0..N], u[0..N-1].
  struct Reference {
    StateTrajectory x{};
    InputTrajectory u{};
  };

  /// Validates the config (throws std::invalid_argument) and sizes the problem.
  explicit NmpcTracker(const ControlConfig& config);

  /// One SQP solve from state x0 with the last applied input u_prev.
  NmpcSolveInfo solve(const State& x0, const Input& u_prev, const Reference& ref) noexcept;

  /// Shifts the warm start by `steps` horizon steps (period / step_s per tick).
  void shift(double steps) noexcept;
  /// Cold start at the next solve (inputs initialised from the reference).
  void reset() noexcept { warm_ = false; qp_.reset(); }
  /// Sets the warm start explicitly (tests, hand-over).
  void set_warm_start(const InputTrajectory& u) noexcept {
    u_bar_ = u;
    warm_ = true;
  }

  /// Builds the horizon reference from the path: starts at the projection of
  /// x0, advances along the path with the speed profile, heading from the path
  /// (yaw unwrapped around x0's yaw). From x0's heading the reference heading
  /// turns towards the path's at most at min(yaw_rate_max_radps,
  /// 0.5 x a_max_mps2 / v), v = `speed_mps` (the last command's horizontal
  /// speed): turning at w while moving at v takes v x w of body-frame
  /// acceleration to hold the velocity's direction, and half the budget is
  /// left for that, so the body is not swept sideways through a turn taken
  /// at speed. Returns false when the path is empty.
  bool build_reference(PathReference& path, const State& x0, Reference& ref, double& cross_track_m,
                       double speed_mps = 0.0) const noexcept;

  /// The cost of an input trajectory (the objective the solver minimises).
  double cost(const State& x0, const Input& u_prev, const Reference& ref,
              const InputTrajectory& u) const noexcept;

  /// Whether u satisfies bounds and rate limits within `tol`.
  bool feasible(const Input& u_prev, const InputTrajectory& u, double tol) const noexcept;

  const InputTrajectory& inputs() const noexcept { return u_bar_; }
  const StateTrajectory& predicted_states() const noexcept { return x_bar_; }
  int horizon() const noexcept { return n_; }
  double step_s() const noexcept { return dt_; }
  const Input& lower_bound() const noexcept { return u_lo_; }
  const Input& upper_bound() const noexcept { return u_hi_; }
  /// Largest change of u_0 from u_prev (one period) and between later steps.
  const Input& first_rate_limit() const noexcept { return r0_; }
  const Input& rate_limit() const noexcept { return r_; }

 private:
  void rollout(const State& x0, const InputTrajectory& u, StateTrajectory& x) const noexcept;
  void clip(const Input& u_prev, InputTrajectory& u) const noexcept;
  void condense(const Input& u_prev, const Reference& ref) noexcept;

  int n_ = 0;
  double dt_ = 0.1;
  int sqp_iterations_ = 1;
  QpSettings qp_settings_{};
  State q_, qf_;
  Input r_weight_, rd_weight_, u_lo_, u_hi_, r0_, r_;
  double a_max_mps2_ = 1.0;  // ControlLimits::a_max_mps2: the heading reference's turn rate
  bool warm_ = false;
  InputTrajectory u_bar_{}, u_try_{};
  StateTrajectory x_bar_{}, x_try_{};
  std::array<typename Model::StateMatrix, NMAX> a_{};
  std::array<typename Model::InputMatrix, NMAX> b_{};
  std::array<State, NMAX> e_{};
  // g_[k][j] = d x_(k+1) / d u_j for j <= k.
  std::array<std::array<typename Model::InputMatrix, NMAX>, NMAX> g_{};
  RateQp<NU, NMAX> qp_;
};

using LeggedTracker = NmpcTracker<LeggedModel>;
using AerialTracker = NmpcTracker<AerialModel>;
extern template class NmpcTracker<LeggedModel>;
extern template class NmpcTracker<AerialModel>;

}  // namespace stage::control
