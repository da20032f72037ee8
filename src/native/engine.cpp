#include "engine.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace fttpnn {

namespace {

double max_abs(const Vec& v) {
  double peak = 0.0;
  for (int i = 0; i < v.size(); ++i) {
    const double a = std::abs(v[i]);
    if (!(a <= peak)) peak = a;  // a NaN wins, and stays
  }
  return peak;
}

template <typename V>
void put(double* dst, int64_t row, const V& v) {  // a Vec or a configuration (QVec)
  if (dst == nullptr) return;
  const int64_t w = v.size();
  for (int64_t i = 0; i < w; ++i) dst[row * w + i] = v[i];
}

template <>
void put(double* dst, int64_t row, const Mat& a) {
  if (dst == nullptr) return;
  const int64_t r = a.rows(), c = a.cols();
  for (int64_t i = 0; i < r; ++i)
    for (int64_t j = 0; j < c; ++j) dst[(row * r + i) * c + j] = a(i, j);
}

// The torque ABA gets at one integrator stage, as fttpnn_pin.sim.plant.stage_torque: the held
// torque minus the URDF's damping, then minus the extra viscous and the Coulomb friction.
void stage_torque(const Loop& loop, const Vec& held, const Vec& v, Vec& out) {
  out = held;
  const int n = static_cast<int>(held.size());
  for (int i = 0; i < n; ++i) {
    double t = held[i] - (loop.damping.size() ? loop.damping[i] : 0.0) * v[i];
    if (loop.viscous.size()) t = t - loop.viscous[i] * v[i];
    if (loop.coulomb.size()) t = t - loop.coulomb[i] * std::tanh(v[i] / loop.friction_velocity);
    out[i] = t;
  }
}

bool has_friction(const Loop& loop) { return loop.viscous.size() || loop.coulomb.size(); }

}  // namespace

size_t CircleFunnel::dim() const {
  if (kind == 1) return goal.size();
  if (kind == 3) return breaks.size() > 1 ? coefficients.size() / ((order + 1) * (breaks.size() - 1)) : 0;
  return centre.size();
}

void CircleFunnel::at(double t, double* xd, double* dxd, double* ddxd, double& beta,
                      double& beta_dot) const {
  const size_t m = dim();
  if (kind == 1) {  // min_jerk, as fttpnn_pin.scenario.trajectory.min_jerk_law
    const double tau = std::min(std::max(t / move_time, 0.0), 1.0);
    const double s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    const double ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / move_time;
    const double dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (move_time * move_time);
    for (size_t i = 0; i < m; ++i) {
      const double d = goal[i] - start[i];
      xd[i] = start[i] + s * d;
      dxd[i] = ds * d;
      ddxd[i] = dds * d;
    }
  } else if (kind == 2) {  // lissajous
    const double su = std::sin(rates[0] * t + phases[0]), cu = std::cos(rates[0] * t + phases[0]);
    const double sv = std::sin(rates[1] * t + phases[1]), cv = std::cos(rates[1] * t + phases[1]);
    const double au = amplitudes[0], av = amplitudes[1], wu = rates[0], wv = rates[1];
    for (size_t i = 0; i < m; ++i) {
      xd[i] = centre[i] + au * su * u[i] + av * sv * v[i];
      dxd[i] = au * wu * cu * u[i] + av * wv * cv * v[i];
      ddxd[i] = -au * wu * wu * su * u[i] - av * wv * wv * sv * v[i];
    }
  } else if (kind == 3) {  // piecewise polynomials: Horner's rule with two derivatives
    const size_t pieces = breaks.size() - 1;
    const bool outside = t < breaks.front() || t > breaks.back();
    const double tc = std::min(std::max(t, breaks.front()), breaks.back());
    size_t k = static_cast<size_t>(
        std::upper_bound(breaks.begin(), breaks.end(), tc) - breaks.begin());
    k = k == 0 ? 0 : std::min(k - 1, pieces - 1);
    const double h = tc - breaks[k];
    for (size_t i = 0; i < m; ++i) {
      double x = 0.0, dx = 0.0, ddx = 0.0;
      for (int j = 0; j <= order; ++j) {
        const int p = order - j;  // the power of this coefficient
        const double c = coefficients[(static_cast<size_t>(j) * pieces + k) * m + i];
        if (p >= 2) ddx = ddx * h + p * (p - 1) * c;
        if (p >= 1) dx = dx * h + p * c;
        x = x * h + c;
      }
      xd[i] = x;
      dxd[i] = outside ? 0.0 : dx;
      ddxd[i] = outside ? 0.0 : ddx;
    }
  } else {  // circle
    const double ang = rate * t + phase;
    const double c = std::cos(ang), s = std::sin(ang), r = radius, w = rate;
    for (size_t i = 0; i < m; ++i) {
      xd[i] = centre[i] + r * (c * u[i] + s * v[i]);
      dxd[i] = r * w * (-s * u[i] + c * v[i]);
      ddxd[i] = -r * w * w * (c * u[i] + s * v[i]);
    }
  }
  if (t >= T) {
    beta = beta_inf;
    beta_dot = 0.0;
    return;
  }
  const double tb = std::max(t, 0.0);
  const double uu = 1.0 - tb / T;
  const double rho = L1 - L2 * std::cos(M_PI * tb / T);
  const double k = rho / (1.0 - rho);
  const double k_dot = L2 * M_PI / T * std::sin(M_PI * tb / T) / ((1.0 - rho) * (1.0 - rho));
  const double uk = std::exp(k * std::log(uu));
  beta = uk * (beta0 - beta_inf) + beta_inf;
  beta_dot = (beta0 - beta_inf) * uk * (k_dot * std::log(uu) - k / (T * uu));
}

// --- the sampled loop ----------------------------------------------------------------------

SampledRun::SampledRun(Arm* plant, Arm* nominal, Arm* payload, const ControlSpec& control,
                       const GridReference& ref, const Loop& loop, const Outputs& out,
                       const QVec& q0, const Vec& dq0, ExternalLaw law)
    : plant_(plant),
      nominal_(nominal),
      payload_(payload),
      ctrl_(control, nominal->n(), nominal->m(), nominal),
      law_(std::move(law)),
      ref_(ref),
      loop_(loop),
      out_(out),
      n_(nominal->n()),
      m_(nominal->m()),
      q_(q0),
      dq_(dq0),
      tau_prev_(Vec::Zero(nominal->n())),
      beta_(nominal->m()),
      beta_dot_(nominal->m()) {
  if ((control.kind == Kind::External) != static_cast<bool>(law_))
    throw std::invalid_argument("engine: an external law goes with Kind::External, and only");
  if (nominal->pose() && (ref.beta_rot == nullptr || ref.beta_rot_dot == nullptr))
    throw std::invalid_argument("engine: a pose task needs the rotational funnel beta_rot");
  sensed_ = loop.delay > 0 || loop.q_quantum > 0.0 || loop.q_noise != nullptr ||
            loop.dq_noise != nullptr;
  history_q_.assign(static_cast<size_t>(loop.delay + 1), q0);
  history_dq_.assign(static_cast<size_t>(loop.delay + 1), dq0);
}

void SampledRun::measure(int64_t k) {
  // What the controller reads at t_k: the state d periods ago, quantised, with noise.
  const size_t slots = history_q_.size();
  history_q_[static_cast<size_t>(k) % slots] = q_;
  history_dq_[static_cast<size_t>(k) % slots] = dq_;
  const size_t then = static_cast<size_t>(std::max<int64_t>(k - loop_.delay, 0)) % slots;
  qm_ = history_q_[then];
  dqm_ = history_dq_[then];
  // The encoder reads angles: a continuous joint's is atan2(sin, cos), put back as (cos, sin)
  // (as fttpnn_pin.sim.engine.python._Sensor).
  const bool turned =
      nominal_->continuous() && (loop_.q_quantum > 0.0 || loop_.q_noise != nullptr);
  if (!turned) {
    if (loop_.q_quantum > 0.0) {
      for (int i = 0; i < n_; ++i)
        qm_[i] = std::floor(qm_[i] / loop_.q_quantum + 0.5) * loop_.q_quantum;
    }
    if (loop_.q_noise != nullptr)
      for (int i = 0; i < n_; ++i) qm_[i] += loop_.q_noise[k * n_ + i];
  } else {
    Vec angle;
    nominal_->angles(qm_, angle);
    if (loop_.q_quantum > 0.0) {
      for (int i = 0; i < n_; ++i)
        angle[i] = std::floor(angle[i] / loop_.q_quantum + 0.5) * loop_.q_quantum;
    }
    if (loop_.q_noise != nullptr)
      for (int i = 0; i < n_; ++i) angle[i] += loop_.q_noise[k * n_ + i];
    nominal_->configuration(angle, qm_);
  }
  if (loop_.dq_noise != nullptr)
    for (int i = 0; i < n_; ++i) dqm_[i] += loop_.dq_noise[k * n_ + i];
}

void SampledRun::plant_period(const Vec& tau, int64_t k) {
  // Zero-order hold: RK4 on ABA over one period, as fttpnn_pin.sim.plant.rk4_step.
  Arm* arm = plant_;
  const double h = loop_.dt / loop_.substeps, h2 = 0.5 * h, h6 = h / 6.0;
  const bool damped = loop_.damping.size() > 0 && loop_.damping.cwiseAbs().maxCoeff() > 0.0;
  Vec held = tau;
  if (loop_.disturbance != nullptr)
    for (int i = 0; i < n_; ++i) held[i] += loop_.disturbance[k * n_ + i];
  Vec a1, a2, a3, a4, v2, v3, v4, stage, step;
  QVec q2, q3, q4;
  // ABA ignores the URDF's damping and friction: each stage subtracts them from the held
  // torque itself.
  const bool rubbing = has_friction(loop_);
  auto accel = [&](const QVec& q, const Vec& v, Vec& a) {
    if (rubbing) {
      stage_torque(loop_, held, v, stage);
      arm->aba(q, v, stage, a);
    } else if (damped) {
      stage = held - loop_.damping.cwiseProduct(v);
      arm->aba(q, v, stage, a);
    } else {
      arm->aba(q, v, held, a);
    }
  };
  if (arm->continuous()) {
    // A continuous joint's q is (cos, sin): every stage's q by pinocchio::integrate from q_
    // (as fttpnn_pin.sim.plant._lie_rk4), never q + h v.
    for (int sub = 0; sub < loop_.substeps; ++sub) {
      accel(q_, dq_, a1);
      v2 = dq_ + h2 * a1;
      step = h2 * dq_;
      arm->integrate(q_, step, q2);
      accel(q2, v2, a2);
      v3 = dq_ + h2 * a2;
      step = h2 * v2;
      arm->integrate(q_, step, q3);
      accel(q3, v3, a3);
      v4 = dq_ + h * a3;
      step = h * v3;
      arm->integrate(q_, step, q4);
      accel(q4, v4, a4);
      step = h6 * (dq_ + 2.0 * (v2 + v3) + v4);
      arm->integrate(q_, step, q2);
      q_ = q2;
      dq_ = dq_ + h6 * (a1 + 2.0 * (a2 + a3) + a4);
    }
    return;
  }
  for (int sub = 0; sub < loop_.substeps; ++sub) {
    accel(q_, dq_, a1);
    q2 = q_ + h2 * dq_;
    v2 = dq_ + h2 * a1;
    accel(q2, v2, a2);
    q3 = q_ + h2 * v2;
    v3 = dq_ + h2 * a2;
    accel(q3, v3, a3);
    q4 = q_ + h * v3;
    v4 = dq_ + h * a3;
    accel(q4, v4, a4);
    q_ = q_ + h6 * (dq_ + 2.0 * (v2 + v3) + v4);
    dq_ = dq_ + h6 * (a1 + 2.0 * (a2 + a3) + a4);
  }
}

void SampledRun::record_model(int64_t k) {
  const int64_t row = k / loop_.model_every;
  plant_->joint_dynamics(q_, dq_, H_, C_, g_);
  workspace_dynamics(H_, C_, g_, J_, Jdot_, Hx_, Cx_, gx_);
  put(out_.hx_true, row, Hx_);
  put(out_.cx_true, row, Cx_);
  put(out_.gx_true, row, gx_);
  if (out_.hx_hat != nullptr) {
    put(out_.hx_hat, row, ctrl_.hx());
    put(out_.cx_hat, row, ctrl_.cx());
    put(out_.gx_hat, row, ctrl_.gx());
  }
}

void SampledRun::command(const RefPoint& ref, const Measured& s) {
  if (law_) {
    // e and de as fttpnn_pin.control.measurement.measure builds them
    nominal_->task_error(ref.xd, s.x, e_);
    de_.resize(m_);
    for (int i = 0; i < m_; ++i) de_[i] = ref.dxd[i] - s.dx[i];
    tau_cmd_.resize(n_);
    law_(k_, s, e_, de_, tau_cmd_);
  } else {
    ctrl_.sampled(ref, s, loop_.dt, tau_cmd_);
  }
  ctrl_.nullspace(s, tau_cmd_);
}

Status SampledRun::advance(int64_t until) {
  Status st;
  const int64_t last = loop_.steps;
  for (; k_ < std::min<int64_t>(until, last + 1); ++k_) {
    if (stop_ != nullptr && stop_->load(std::memory_order_relaxed)) break;  // paused here
    const int64_t k = k_;
    if (k == loop_.payload_step && payload_ != nullptr) plant_ = payload_;
    nominal_->kinematics(q_, dq_, x_, dx_, J_, Jdot_);  // the true state: recorded
    if (sensed_) {
      measure(k);
      nominal_->kinematics(qm_, dqm_, xm_, dxm_, Jm_, Jdotm_);
    }
    // the funnel per coordinate: beta on positions, beta_rot on a pose's rotations
    const bool pose = nominal_->pose();
    for (int i = 0; i < m_; ++i) {
      const bool rotational = pose && i >= 3;
      beta_[i] = rotational ? ref_.beta_rot[k] : ref_.beta[k];
      beta_dot_[i] = rotational ? ref_.beta_rot_dot[k] : ref_.beta_dot[k];
    }
    const RefPoint ref{ref_.xd + k * m_, ref_.dxd + k * m_, ref_.ddxd + k * m_, beta_.data(),
                       beta_dot_.data()};
    // the law, then (n > m) the posture in its null space, both on the measured state
    if (sensed_) {
      command(ref, Measured{qm_, dqm_, xm_, dxm_, Jm_, Jdotm_});
    } else {
      command(ref, Measured{q_, dq_, x_, dx_, J_, Jdot_});
    }
    tau_ = tau_cmd_;
    // The actuator chain, as fttpnn_pin.sim.engine.python.actuate: rate limit (against the
    // previous applied torque), saturation, speed-torque envelope (at the plant's true dq), lag.
    for (int i = 0; i < n_; ++i) {
      const double rate = loop_.rate_limit.size() ? loop_.rate_limit[i] : INFINITY;
      if (std::isfinite(rate) && k > 0) {
        // only a change larger than the limit is touched: an unlimited one stays bit-exact
        const double step = rate * loop_.dt, change = tau_[i] - tau_prev_[i];
        if (change > step) tau_[i] = tau_prev_[i] + step;
        if (change < -step) tau_[i] = tau_prev_[i] - step;
      }
      const double limit = loop_.torque_limit.size() ? loop_.torque_limit[i] : INFINITY;
      if (std::isfinite(limit)) tau_[i] = std::min(std::max(tau_[i], -limit), limit);
      const double stall = loop_.stall_torque.size() ? loop_.stall_torque[i] : INFINITY;
      if (std::isfinite(stall)) {
        double bound = stall * std::max(0.0, 1.0 - std::abs(dq_[i]) / loop_.no_load_speed[i]);
        if (!(tau_[i] * dq_[i] > 0.0)) bound = stall;  // braking (or at rest)
        tau_[i] = std::min(std::max(tau_[i], -bound), bound);
      }
      if (loop_.lag > 0.0) tau_[i] = tau_prev_[i] + loop_.lag * (tau_[i] - tau_prev_[i]);
    }
    // The guard watches the torque reaching the plant (a saturated runaway command is a
    // result, not a divergence); a non-finite command is a divergence either way.
    const double peak = max_abs(tau_);
    if (!(peak <= loop_.max_torque) || !std::isfinite(max_abs(tau_cmd_))) {
      st.code = 2;
      st.step = k;
      st.value = peak;
      return st;
    }
    tau_prev_ = tau_;
    put(out_.q, k, q_);
    put(out_.dq, k, dq_);
    put(out_.tau, k, tau_);
    put(out_.tau_cmd, k, tau_cmd_);
    put(out_.x, k, x_);
    put(out_.dx, k, dx_);
    if (out_.eps != nullptr) put(out_.eps, k, ctrl_.eps());
    if (k % loop_.model_every == 0) {
      // (51)-(53) divide by J; the redundant form by J H^-1 J^T, singular with J J^T
      const double det = n_ == m_ ? J_.determinant() : Mat(J_ * J_.transpose()).determinant();
      if (std::abs(det) == 0.0) {
        st.code = 4;
        st.step = k;
        return st;
      }
      if (out_.hx_true != nullptr) record_model(k);  // left out: no file, no estimate
    }
    if (k == last) {
      ++k_;
      st.code = 1;
      st.step = last;
      return st;
    }
    plant_period(tau_, k);
    const double speed = max_abs(dq_);
    if (!(speed <= loop_.max_speed)) {
      st.code = 3;
      st.step = k + 1;
      st.value = speed;
      return st;
    }
  }
  st.code = k_ > last ? 1 : 0;
  st.step = k_;
  return st;
}

// --- a batch of sampled runs ----------------------------------------------------------------

bool run_batch(const std::vector<SampledRun*>& runs, int threads,
               const std::function<bool()>& interrupted, double poll,
               std::vector<Status>& statuses, std::vector<double>& walls,
               std::vector<std::exception_ptr>& errors) {
  const size_t count = runs.size();
  statuses.assign(count, Status{});
  walls.assign(count, 0.0);
  errors.assign(count, nullptr);
  std::atomic<bool> stop{false};
  std::atomic<size_t> next{0};
  std::mutex mutex;
  std::condition_variable finished;
  int running = 0;
  auto work = [&]() {
    for (size_t i = next.fetch_add(1); i < count; i = next.fetch_add(1)) {
      if (stop.load(std::memory_order_relaxed)) break;  // the rest stay unstarted (code 0)
      SampledRun* run = runs[i];
      run->watch(&stop);
      const auto started = std::chrono::steady_clock::now();
      try {
        statuses[i] = run->advance(std::numeric_limits<int64_t>::max());
      } catch (...) {
        errors[i] = std::current_exception();
      }
      walls[i] = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      run->watch(nullptr);
    }
    std::lock_guard<std::mutex> lock(mutex);
    --running;
    finished.notify_all();
  };
  const int spawned = std::max(1, std::min<int>(threads, static_cast<int>(count)));
  running = spawned;
  std::vector<std::thread> pool;
  pool.reserve(static_cast<size_t>(spawned));
  for (int t = 0; t < spawned; ++t) pool.emplace_back(work);
  bool stopped = false;
  const auto wait = std::chrono::duration<double>(poll);
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mutex);
      if (finished.wait_for(lock, wait, [&] { return running == 0; })) break;
    }
    if (!stopped && interrupted && interrupted()) {
      stopped = true;
      stop.store(true, std::memory_order_relaxed);
    }
  }
  for (auto& thread : pool) thread.join();
  return stopped;
}

// --- the continuous loop -------------------------------------------------------------------

namespace {

// Dormand-Prince 5(4), as scipy.integrate.RK45 (tableau, error estimate, dense output).
constexpr std::array<double, 6> kC{0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0};
constexpr double kA[6][5] = {
    {0, 0, 0, 0, 0},
    {1.0 / 5, 0, 0, 0, 0},
    {3.0 / 40, 9.0 / 40, 0, 0, 0},
    {44.0 / 45, -56.0 / 15, 32.0 / 9, 0, 0},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729, 0},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656}};
constexpr std::array<double, 6> kB{35.0 / 384, 0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784,
                                   11.0 / 84};
constexpr std::array<double, 7> kE{-71.0 / 57600,     0, 71.0 / 16695, -71.0 / 1920,
                                   17253.0 / 339200, -22.0 / 525, 1.0 / 40};
constexpr double kP[7][4] = {
    {1, -8048581381.0 / 2820520608, 8663915743.0 / 2820520608, -12715105075.0 / 11282082432},
    {0, 0, 0, 0},
    {0, 131558114200.0 / 32700410799, -68118460800.0 / 10900136933,
     87487479700.0 / 32700410799},
    {0, -1754552775.0 / 470086768, 14199869525.0 / 1410260304, -10690763975.0 / 1880347072},
    {0, 127303824393.0 / 49829197408, -318862633887.0 / 49829197408,
     701980252875.0 / 199316789632},
    {0, -282668133.0 / 205662961, 2019193451.0 / 616988883, -1453857185.0 / 822651844},
    {0, 40617522.0 / 29380423, -110615467.0 / 29380423, 69997945.0 / 29380423}};
constexpr double kSafety = 0.9, kMinFactor = 0.2, kMaxFactor = 10.0;

using State = std::vector<double>;

double rms(const State& v) {
  double acc = 0.0;
  for (double x : v) acc += x * x;
  return std::sqrt(acc / static_cast<double>(v.size()));
}

class ClosedLoop {
 public:
  ClosedLoop(Arm* plant, Arm* nominal, const ControlSpec& control, const CircleFunnel& ref,
             const Loop& loop)
      : plant_(plant),
        nominal_(nominal),
        ctrl_(control, nominal->n(), nominal->m(), nominal),
        ref_(ref),
        loop_(loop),
        n_(nominal->n()),
        m_(nominal->m()),
        xd_(m_),
        dxd_(m_),
        ddxd_(m_),
        beta_(m_),
        beta_dot_(m_) {}

  int size() const { return 2 * n_ + ctrl_.state_size(); }
  Controller& controller() { return ctrl_; }
  void use_plant(Arm* plant) { plant_ = plant; }
  int64_t evaluations = 0;

  // The torque (commanded, applied) at (t, y), and the kinematics there.
  void torque(double t, const double* y) {
    if (nominal_->continuous()) {  // y holds the joint angles: the configuration from them
      angles_ = Eigen::Map<const Eigen::VectorXd>(y, n_);
      nominal_->configuration(angles_, q_);
    } else {
      q_ = Eigen::Map<const Eigen::VectorXd>(y, n_);
    }
    dq_ = Eigen::Map<const Eigen::VectorXd>(y + n_, n_);
    nominal_->kinematics(q_, dq_, x_, dx_, J_, Jdot_);
    double beta = 0.0, beta_dot = 0.0;
    ref_.at(t, xd_.data(), dxd_.data(), ddxd_.data(), beta, beta_dot);
    std::fill(beta_.begin(), beta_.end(), beta);
    std::fill(beta_dot_.begin(), beta_dot_.end(), beta_dot);
    const RefPoint ref{xd_.data(), dxd_.data(), ddxd_.data(), beta_.data(), beta_dot_.data()};
    ctrl_.continuous(ref, Measured{q_, dq_, x_, dx_, J_, Jdot_}, y + 2 * n_, tau_cmd_,
                     dstate_ptr_);
    tau_ = tau_cmd_;
    for (int i = 0; i < n_; ++i) {
      const double limit = loop_.torque_limit.size() ? loop_.torque_limit[i] : INFINITY;
      if (std::isfinite(limit)) tau_[i] = std::min(std::max(tau_[i], -limit), limit);
    }
  }

  void rhs(double t, const double* y, double* dy) {
    ++evaluations;
    dstate_ptr_ = dy + 2 * n_;
    torque(t, y);
    dstate_ptr_ = nullptr;
    held_ = tau_;
    if (has_friction(loop_)) {
      stage_torque(loop_, tau_, dq_, held_);
    } else if (loop_.damping.size() > 0) {
      held_ -= loop_.damping.cwiseProduct(dq_);
    }
    plant_->aba(q_, dq_, held_, ddq_);
    for (int i = 0; i < n_; ++i) {
      dy[i] = dq_[i];
      dy[n_ + i] = ddq_[i];
    }
  }

  QVec q_;  // the configuration (nq)
  Vec dq_, x_, dx_, tau_, tau_cmd_;
  Mat J_, Jdot_;

 private:
  Vec angles_;
  Arm* plant_;
  Arm* nominal_;
  Controller ctrl_;
  CircleFunnel ref_;
  Loop loop_;
  int n_, m_;
  std::vector<double> xd_, dxd_, ddxd_;
  std::vector<double> beta_, beta_dot_;  // the same funnel on every coordinate
  double* dstate_ptr_ = nullptr;
  Vec held_, ddq_;
};

}  // namespace

Status run_continuous(Arm* plant, Arm* nominal, Arm* payload, double payload_time,
                      const ControlSpec& control, const CircleFunnel& ref, const Loop& loop,
                      const Tolerances& tol, const Outputs& out, const QVec& q0,
                      const Vec& dq0) {
  if (nominal->pose() || nominal->n() != nominal->m())
    throw std::invalid_argument("engine: the continuous mode runs square position tasks only");
  const size_t rm = static_cast<size_t>(nominal->m());
  const bool plane = ref.centre.size() == rm && ref.u.size() == rm && ref.v.size() == rm;
  const bool sized =
      ref.kind == 0   ? plane
      : ref.kind == 1 ? ref.start.size() == rm && ref.goal.size() == rm && ref.move_time > 0
      : ref.kind == 2 ? plane && ref.amplitudes.size() == 2 && ref.rates.size() == 2 &&
                            ref.phases.size() == 2
      : ref.kind == 3 ? ref.breaks.size() >= 2 && ref.order >= 0 &&
                            ref.coefficients.size() ==
                                static_cast<size_t>(ref.order + 1) * (ref.breaks.size() - 1) * rm
                      : false;
  if (!sized)
    throw std::invalid_argument("engine: the reference's kind or sizes do not fit the arm");
  ClosedLoop cl(plant, nominal, control, ref, loop);
  const int n = nominal->n();
  const int size = cl.size();
  State y(size, 0.0), y_new(size), f(size), f_new(size), dy(size), err(size), scale(size);
  std::array<State, 7> K;
  for (auto& k : K) k.assign(size, 0.0);
  Vec angle0;
  nominal->angles(q0, angle0);  // q0 itself on a revolute arm
  for (int i = 0; i < n; ++i) {
    y[i] = angle0[i];
    y[n + i] = dq0[i];
  }
  const int64_t steps = loop.steps;
  const double t_end = steps * loop.dt;
  Status st;
  int64_t next = 0;  // the next grid instant to record
  Mat H, C, Hx, Cx;
  Vec g, gx;
  auto record = [&](double t, const double* yk) -> bool {
    cl.torque(t, yk);
    put(out.q, next, cl.q_);
    put(out.dq, next, cl.dq_);
    put(out.tau, next, cl.tau_);
    put(out.tau_cmd, next, cl.tau_cmd_);
    put(out.x, next, cl.x_);
    put(out.dx, next, cl.dx_);
    if (out.eps != nullptr) put(out.eps, next, cl.controller().eps());
    if (next % loop.model_every == 0) {
      if (std::abs(cl.J_.determinant()) == 0.0) {
        st.code = 4;
        st.step = next;
        st.time = t;
        return false;
      }
      const int64_t row = next / loop.model_every;
      Arm* truth = (payload != nullptr && t >= payload_time) ? payload : plant;
      truth->joint_dynamics(cl.q_, cl.dq_, H, C, g);
      workspace_dynamics(H, C, g, cl.J_, cl.Jdot_, Hx, Cx, gx);
      put(out.hx_true, row, Hx);
      put(out.cx_true, row, Cx);
      put(out.gx_true, row, gx);
      if (out.hx_hat != nullptr) {
        put(out.hx_hat, row, cl.controller().hx());
        put(out.cx_hat, row, cl.controller().cx());
        put(out.gx_hat, row, cl.controller().gx());
      }
    }
    const double peak = max_abs(cl.tau_);
    if (!(peak <= loop.max_torque) || !std::isfinite(max_abs(cl.tau_cmd_))) {
      st.code = 2;
      st.step = next;
      st.value = peak;
      st.time = t;
      return false;
    }
    ++next;
    return true;
  };
  if (!record(0.0, y.data())) return st;

  // Segments: [0, payload_time) on the nominal plant, then the rest on the payload model.
  std::vector<std::pair<double, Arm*>> segments;
  if (payload != nullptr && payload_time > 0.0 && payload_time < t_end) {
    segments.push_back({payload_time, plant});
    segments.push_back({t_end, payload});
  } else {
    segments.push_back({t_end, (payload != nullptr && payload_time <= 0.0) ? payload : plant});
  }
  const double exponent = -1.0 / 5.0;
  double t = 0.0;
  for (const auto& [t_bound, arm] : segments) {
    cl.use_plant(arm);
    cl.rhs(t, y.data(), f.data());
    // Initial step, as scipy.integrate._ivp.common.select_initial_step (order 4).
    double h_abs = tol.first_step;
    if (h_abs <= 0.0) {
      const double interval = t_bound - t;
      for (int i = 0; i < size; ++i) scale[i] = tol.atol + std::abs(y[i]) * tol.rtol;
      State a(size), b(size);
      for (int i = 0; i < size; ++i) {
        a[i] = y[i] / scale[i];
        b[i] = f[i] / scale[i];
      }
      const double d0 = rms(a), d1 = rms(b);
      double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
      h0 = std::min(h0, interval);
      State y1(size), f1(size);
      for (int i = 0; i < size; ++i) y1[i] = y[i] + h0 * f[i];
      cl.rhs(t + h0, y1.data(), f1.data());
      for (int i = 0; i < size; ++i) a[i] = (f1[i] - f[i]) / scale[i];
      const double d2 = rms(a) / h0;
      const double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? std::max(1e-6, h0 * 1e-3)
                                                     : std::pow(0.01 / std::max(d1, d2), 1.0 / 5);
      h_abs = std::min({100 * h0, h1, interval, tol.max_step});
    }
    while (t < t_bound) {
      const double min_step = 10 * std::abs(std::nextafter(t, INFINITY) - t);
      if (h_abs > tol.max_step) h_abs = tol.max_step;
      if (h_abs < min_step) h_abs = min_step;
      bool accepted = false, rejected = false;
      double h = 0.0, t_new = t;
      while (!accepted) {
        if (h_abs < min_step) {
          st.code = 5;
          st.step = next;
          st.time = t;
          st.value = h_abs;
          return st;
        }
        t_new = t + h_abs;
        if (t_new > t_bound) t_new = t_bound;
        h = t_new - t;
        h_abs = std::abs(h);
        // one Dormand-Prince step
        K[0] = f;
        for (int s = 1; s < 6; ++s) {
          for (int i = 0; i < size; ++i) {
            double acc = 0.0;
            for (int j = 0; j < s; ++j) acc += K[j][i] * kA[s][j];
            dy[i] = y[i] + acc * h;
          }
          cl.rhs(t + kC[s] * h, dy.data(), K[s].data());
        }
        for (int i = 0; i < size; ++i) {
          double acc = 0.0;
          for (int j = 0; j < 6; ++j) acc += K[j][i] * kB[j];
          y_new[i] = y[i] + h * acc;
        }
        cl.rhs(t + h, y_new.data(), f_new.data());
        K[6] = f_new;
        for (int i = 0; i < size; ++i) {
          double acc = 0.0;
          for (int j = 0; j < 7; ++j) acc += K[j][i] * kE[j];
          err[i] = acc * h / (tol.atol + std::max(std::abs(y[i]), std::abs(y_new[i])) * tol.rtol);
        }
        const double norm = rms(err);
        if (std::isfinite(norm) && norm < 1.0) {
          double factor = norm == 0.0 ? kMaxFactor
                                      : std::min(kMaxFactor, kSafety * std::pow(norm, exponent));
          if (rejected) factor = std::min(1.0, factor);
          h_abs *= factor;
          accepted = true;
          ++st.accepted;
        } else {
          h_abs *= std::isfinite(norm)
                       ? std::max(kMinFactor, kSafety * std::pow(norm, exponent))
                       : kMinFactor;
          rejected = true;
          ++st.rejected;
        }
      }
      // dense output on the grid instants inside (t, t_new]
      while (next <= steps && next * loop.dt <= t_new + 1e-12 * loop.dt) {
        const double tk = std::min(next * loop.dt, t_new);
        const double xi = (tk - t) / h;
        std::array<double, 4> powers{xi, xi * xi, xi * xi * xi, xi * xi * xi * xi};
        for (int i = 0; i < size; ++i) {
          double acc = 0.0;
          for (int j = 0; j < 7; ++j) {
            double qj = 0.0;
            for (int p = 0; p < 4; ++p) qj += kP[j][p] * powers[p];
            acc += K[j][i] * qj;
          }
          dy[i] = y[i] + h * acc;
        }
        if (!record(tk, dy.data())) {
          st.evaluations = cl.evaluations;
          return st;
        }
      }
      t = t_new;
      y = y_new;
      f = f_new;
      const double speed = max_abs(Vec(Eigen::Map<const Eigen::VectorXd>(y.data() + n, n)));
      if (!(speed <= loop.max_speed)) {
        st.code = 3;
        st.step = next;
        st.value = speed;
        st.time = t;
        st.evaluations = cl.evaluations;
        return st;
      }
    }
  }
  st.code = 1;
  st.step = steps;
  st.time = t;
  st.evaluations = cl.evaluations;
  return st;
}

}  // namespace fttpnn
