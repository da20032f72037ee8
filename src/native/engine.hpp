// The closed loop, compiled: the sampled-data loop and the continuous-time loop.
//
// Sampled (fttpnn_pin.sim.engine.python is the reference): every control period the controller
// reads the measured state and the nominal arm's kinematics, returns a torque, the actuator
// applies it (the actuator chain: rate limit, saturation, speed-torque envelope, lag) and holds
// it while the plant, pinocchio::aba on the true model (its armature included) with the
// joints' damping and friction at every stage, is integrated by fixed-step RK4. Continuous
// (fttpnn_pin.sim.engine.continuous's python_continuous is the reference): the same laws in
// continuous time, the closed loop one ODE in (q, dq, controller state),
// integrated by the Dormand-Prince 5(4) pair with scipy's RK45 step control and dense output,
// recorded on the control grid.
#pragma once

#include "arm.hpp"
#include "control.hpp"

#include <atomic>
#include <cstdint>
#include <exception>
#include <functional>
#include <vector>

namespace fttpnn {

// Where a run is written: row-major arrays the caller owns, one row per control instant
// (N rows) or per model-log instant (K rows). Optional outputs are null.
struct Outputs {
  double* q = nullptr;        // (N, nq) the configuration (a continuous joint's cos, sin)
  double* dq = nullptr;       // (N, n)
  double* tau = nullptr;      // (N, n) applied torque
  double* tau_cmd = nullptr;  // (N, n) commanded torque, or null
  double* x = nullptr;        // (N, m)
  double* dx = nullptr;       // (N, m)
  double* eps = nullptr;      // (N, m), FTTP-NN only, or null
  double* hx_true = nullptr;  // (K, m, m), or null (sampled mode: no model log)
  double* cx_true = nullptr;  // (K, m, m), null with hx_true
  double* gx_true = nullptr;  // (K, m), null with hx_true
  double* hx_hat = nullptr;   // (K, m, m), FTTP-NN only, or null
  double* cx_hat = nullptr;
  double* gx_hat = nullptr;
};

// The reference on the control grid (sampled mode): rows of x_d, its derivatives, beta.
struct GridReference {
  const double* xd = nullptr;    // (N, m)
  const double* dxd = nullptr;   // (N, m)
  const double* ddxd = nullptr;  // (N, m)
  const double* beta = nullptr;  // (N,) the funnel on the position coordinates
  const double* beta_dot = nullptr;
  const double* beta_rot = nullptr;  // (N,) on a pose's rotational ones (null otherwise)
  const double* beta_rot_dot = nullptr;
};

// The reference as functions of time (continuous mode) and the funnel (12), as
// fttpnn_pin.scenario.trajectory.Trajectory and fttpnn_pin.control.funnel.Funnel. Named for
// its first kind; `kind` picks the reference:
//   0 circle:    centre + radius (cos(rate t + phase) u + sin(rate t + phase) v)
//   1 min_jerk:  start + (goal - start) s(tau), s = 10 tau^3 - 15 tau^4 + 6 tau^5,
//                tau = clip(t / move_time, 0, 1)
//   2 lissajous: centre + a_u sin(w_u t + phi_u) u + a_v sin(w_v t + phi_v) v
//                (amplitudes, rates, phases: 2 each)
//   3 pieces:    piecewise polynomials (the waypoints' quintic spline): breaks (P + 1),
//                coefficients (order + 1, P, m) row-major, highest power first in
//                (t - breaks[i]); held at rest outside [breaks[0], breaks[P]]
struct CircleFunnel {
  int kind = 0;
  std::vector<double> centre, u, v;
  double radius = 0.5, rate = 0.0, phase = 0.0;
  std::vector<double> start, goal;
  double move_time = 1.0;
  std::vector<double> amplitudes, rates, phases;
  std::vector<double> breaks, coefficients;
  int order = 5;
  double T = 1.0, beta0 = 1.0, beta_inf = 0.03, L1 = 0.5, L2 = 0.3;
  // The workspace coordinates m of the reference.
  size_t dim() const;
  void at(double t, double* xd, double* dxd, double* ddxd, double& beta, double& beta_dot) const;
};

struct Loop {
  int steps = 0;            // control periods; N = steps + 1 instants
  double dt = 5e-5;         // control period [s]
  int substeps = 1;         // RK4 steps per period (sampled)
  int model_every = 20;     // log the true (and estimated) H_x, C_x, g_x every this many
  double max_torque = 1e8;  // divergence guards
  double max_speed = 1e4;
  int payload_step = -1;    // from this instant on the plant is the payload model
  Vec damping;              // the plant's joint damping [N m s/rad]
  Vec torque_limit;         // saturation |tau_i| <= limit_i (inf: none)
  Vec rate_limit;           // |dtau_i/dt| <= rate_i [N m/s] (inf: none)
  Vec stall_torque;         // the speed-torque envelope's stall torque [N m] (inf: none)
  Vec no_load_speed;        // its no-load speed [rad/s] (inf: none)
  double lag = 0.0;         // the torque lag's a = 1 - exp(-2 pi bandwidth dt) (0: none)
  Vec viscous;              // extra viscous friction [N m s/rad] (empty: none)
  Vec coulomb;              // Coulomb friction F_c [N m] (empty: none)
  double friction_velocity = 0.01;  // v_s of -F_c tanh(dq / v_s) [rad/s]
  int delay = 0;            // measurement delay [control periods]
  double q_quantum = 0.0;   // encoder resolution [rad] (0: none)
  const double* q_noise = nullptr;      // (N, n) added to the measured angles, or null
  const double* dq_noise = nullptr;     // (N, n) added to the measured dq, or null
  const double* disturbance = nullptr;  // (N, n) external joint torque held over a period
};

// How a run ended (or paused): see fttpnn_pin.sim.engine.
struct Status {
  int code = 0;  // 0 paused at `step`, 1 finished, 2 |tau| guard, 3 |dq| guard, 4 J singular,
                 // 5 the integrator's step underflowed
  int64_t step = 0;
  double value = 0.0;
  double time = 0.0;
  int64_t accepted = 0, rejected = 0, evaluations = 0;  // continuous mode
};

// A law outside the engine (a user's Python controller, issue 23): called once per control
// period k with what the engine's own laws read (the measurement, and the task error e and
// its rate de at it), it writes the commanded torque (n). Everything else stays here: the
// sensor, the null-space term after it, the actuator chain, the guards, RK4 on ABA and the
// recording. It may throw; the run then stops and the exception reaches advance()'s caller.
using ExternalLaw =
    std::function<void(int64_t k, const Measured& s, const Vec& e, const Vec& de, Vec& tau)>;

class SampledRun {
 public:
  // `law`: empty for the engine's own law `control.kind`; set with Kind::External.
  SampledRun(Arm* plant, Arm* nominal, Arm* payload, const ControlSpec& control,
             const GridReference& ref, const Loop& loop, const Outputs& out, const QVec& q0,
             const Vec& dq0, ExternalLaw law = {});
  // Run control instants up to `until` (exclusive; the last instant is `steps`).
  Status advance(int64_t until);
  // A flag another thread may set (a batch's Ctrl-C, run_batch): advance() reads it at the
  // start of every period and, once it is set, pauses there (code 0) as at `until`. Null:
  // none. Reading it changes no number of the run.
  void watch(const std::atomic<bool>* stop) { stop_ = stop; }
  bool external() const { return static_cast<bool>(law_); }

 private:
  void measure(int64_t k);
  void plant_period(const Vec& tau, int64_t k);
  void record_model(int64_t k);
  // The commanded torque at t_k from the measurement: the engine's law, or the external one.
  void command(const RefPoint& ref, const Measured& s);

  Arm* plant_;
  Arm* nominal_;
  Arm* payload_;
  Controller ctrl_;
  ExternalLaw law_;
  Vec e_, de_;  // the task error at the measurement, for the external law
  GridReference ref_;
  Loop loop_;
  Outputs out_;
  int n_, m_;
  int64_t k_ = 0;
  QVec q_, qm_;  // configurations (nq)
  Vec dq_, dqm_, x_, dx_, xm_, dxm_, tau_cmd_, tau_, tau_prev_, ddq_;
  Vec beta_, beta_dot_;  // the funnel at t_k, per coordinate
  Mat J_, Jdot_, Jm_, Jdotm_, H_, C_, Hx_, Cx_;
  Vec g_, gx_;
  std::vector<QVec> history_q_;
  std::vector<Vec> history_dq_;
  bool sensed_;  // whether the controller's measurement differs from the true state
  const std::atomic<bool>* stop_ = nullptr;
};

// A batch of sampled runs of the engine's own laws (issue 34): each run is advanced to its
// end by one of `threads` std::threads, which take the next run's index from an atomic
// counter; every run writes only its own Outputs and its own Status, so the order in which
// the threads take them changes no byte. The calling thread waits, calling `interrupted`
// about every `poll` seconds (bindings.cpp: Python's pending signals, Ctrl-C); once it
// returns true, a flag every run reads each period pauses them all where they are (code 0;
// runs not yet started stay at 0) and run_batch returns true. Fills, per run, its Status,
// its own stepping time [s] (`walls`) and the exception it threw, if any (the others go on).
bool run_batch(const std::vector<SampledRun*>& runs, int threads,
               const std::function<bool()>& interrupted, double poll,
               std::vector<Status>& statuses, std::vector<double>& walls,
               std::vector<std::exception_ptr>& errors);

struct Tolerances {
  double rtol = 1e-6;
  double atol = 1e-9;
  double max_step = 1e-2;
  double first_step = 0.0;  // 0: chosen as scipy does
};

// The continuous loop from t = 0 to steps * dt; the grid instants are recorded. Square
// position tasks only (n == m, no pose): the Python side refuses the others before. The
// ODE's q is the joint angles (n); the configuration (nq) is made from them where it is used.
Status run_continuous(Arm* plant, Arm* nominal, Arm* payload, double payload_time,
                      const ControlSpec& control, const CircleFunnel& ref, const Loop& loop,
                      const Tolerances& tol, const Outputs& out, const QVec& q0, const Vec& dq0);

}  // namespace fttpnn
