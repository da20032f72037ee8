// Python bindings of the engine (nanobind): fttpnn_pin.sim.native. The Python side
// (fttpnn_pin.sim.engine) builds the specs from a pin.Model and a scenario, allocates the
// output arrays and reads them back; this module only runs the loops.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/variant.h>
#include <nanobind/stl/vector.h>

#include <optional>
#include <stdexcept>
#include <string>
#include <variant>

#include "arm.hpp"
#include "control.hpp"
#include "engine.hpp"

namespace nb = nanobind;
using namespace fttpnn;
using nb::literals::operator""_a;

using Array = nb::ndarray<double, nb::numpy, nb::c_contig, nb::device::cpu>;
using Optional = std::optional<Array>;
using VecX = Eigen::VectorXd;
using MatX = Eigen::MatrixXd;

namespace {

// The engine's types have a fixed capacity (arm.hpp): a larger array is refused here rather
// than written past it.
Vec to_vec(const VecX& v) {
  if (v.size() > kMaxDof) throw std::invalid_argument("engine: a vector longer than kMaxDof");
  return Vec(v);
}
Mat to_mat(const MatX& a) {
  if (a.rows() > kMaxDof || a.cols() > kMaxDof)
    throw std::invalid_argument("engine: a matrix larger than kMaxDof");
  return Mat(a);
}

// A controller call's funnel bound: one value for every coordinate, or one per coordinate.
std::vector<double> per_coordinate(const std::variant<double, VecX>& b, size_t m) {
  if (std::holds_alternative<double>(b)) return std::vector<double>(m, std::get<double>(b));
  const VecX& v = std::get<VecX>(b);
  if (static_cast<size_t>(v.size()) != m)
    throw std::invalid_argument("engine: beta needs one value per task coordinate");
  return std::vector<double>(v.data(), v.data() + v.size());
}

double* rows_of(const Optional& a, int64_t rows, int64_t width, const char* name) {
  if (!a) return nullptr;
  int64_t size = 1;
  for (size_t d = 0; d < a->ndim(); ++d) size *= a->shape(d);
  if (size != rows * width || a->ndim() == 0 || a->shape(0) != static_cast<size_t>(rows))
    throw std::invalid_argument(std::string("engine: array '") + name + "' has the wrong shape");
  return a->data();
}

struct GridArrays {
  Array xd, dxd, ddxd, beta, beta_dot;
  Optional beta_rot, beta_rot_dot;
};

struct OutputArrays {
  Array q, dq, tau, x, dx, hx_true, cx_true, gx_true;
  Optional tau_cmd, eps, hx_hat, cx_hat, gx_hat;
};

Outputs outputs(const OutputArrays& o, int64_t rows, int64_t model_rows, int n, int m) {
  Outputs out;
  out.q = rows_of(o.q, rows, n, "q");
  out.dq = rows_of(o.dq, rows, n, "dq");
  out.tau = rows_of(o.tau, rows, n, "tau");
  out.tau_cmd = rows_of(o.tau_cmd, rows, n, "tau_cmd");
  out.x = rows_of(o.x, rows, m, "x");
  out.dx = rows_of(o.dx, rows, m, "dx");
  out.eps = rows_of(o.eps, rows, m, "eps");
  out.hx_true = rows_of(o.hx_true, model_rows, m * m, "Hx_true");
  out.cx_true = rows_of(o.cx_true, model_rows, m * m, "Cx_true");
  out.gx_true = rows_of(o.gx_true, model_rows, m, "gx_true");
  out.hx_hat = rows_of(o.hx_hat, model_rows, m * m, "Hx_hat");
  out.cx_hat = rows_of(o.cx_hat, model_rows, m * m, "Cx_hat");
  out.gx_hat = rows_of(o.gx_hat, model_rows, m, "gx_hat");
  return out;
}

// Keeps the arrays alive as long as the run that writes into them.
struct PySampledRun {
  GridArrays grid;
  OutputArrays out;
  Optional q_noise, dq_noise, disturbance;
  std::unique_ptr<SampledRun> run;
};

nb::tuple status_tuple(const Status& s) {
  return nb::make_tuple(s.code, s.step, s.value, s.time, s.accepted, s.rejected, s.evaluations);
}

}  // namespace

NB_MODULE(native, mod) {
  mod.doc() = "The compiled closed loop of fttpnn-pin (see fttpnn_pin.sim.engine).";
  // the most joints an arm may have here (arm.hpp): a longer arm runs the Python loop
  mod.attr("MAX_DOF") = kMaxDof;

  nb::class_<JointSpec>(mod, "JointSpec")
      .def(nb::init<>())
      .def_rw("parent", &JointSpec::parent)
      .def_rw("type", &JointSpec::type)
      .def_rw("axis", &JointSpec::axis)
      .def_rw("rotation", &JointSpec::rotation)
      .def_rw("translation", &JointSpec::translation)
      .def_rw("mass", &JointSpec::mass)
      .def_rw("lever", &JointSpec::lever)
      .def_rw("inertia", &JointSpec::inertia)
      .def_rw("armature", &JointSpec::armature);

  nb::class_<ArmSpec>(mod, "ArmSpec")
      .def(nb::init<>())
      .def_rw("joints", &ArmSpec::joints)
      .def_rw("tip_parent", &ArmSpec::tip_parent)
      .def_rw("tip_rotation", &ArmSpec::tip_rotation)
      .def_rw("tip_translation", &ArmSpec::tip_translation)
      .def_rw("gravity", &ArmSpec::gravity)
      .def_rw("rows", &ArmSpec::rows)
      .def_rw("pose", &ArmSpec::pose);

  nb::class_<Arm>(mod, "Arm")
      .def(nb::init<const ArmSpec&>())
      .def_prop_ro("n", &Arm::n)
      .def_prop_ro("m", &Arm::m)
      .def_prop_ro("pose", &Arm::pose)
      .def("task_error",
           [](const Arm& a, const VecX& xd, const VecX& x) {
             if (xd.size() != a.m() || x.size() != a.m())
               throw std::invalid_argument("engine: xd and x need the task's m coordinates");
             Vec e;
             a.task_error(xd.data(), to_vec(x), e);
             return VecX(e);
           })
      .def("kinematics",
           [](Arm& a, const VecX& q, const VecX& dq) {
             Vec x, dx;
             Mat J, Jd;
             a.kinematics(to_vec(q), to_vec(dq), x, dx, J, Jd);
             return std::make_tuple(VecX(x), VecX(dx), MatX(J), MatX(Jd));
           })
      .def("aba",
           [](Arm& a, const VecX& q, const VecX& dq, const VecX& tau) {
             Vec ddq;
             a.aba(to_vec(q), to_vec(dq), to_vec(tau), ddq);
             return VecX(ddq);
           })
      .def("joint_dynamics", [](Arm& a, const VecX& q, const VecX& dq) {
        Mat H, C;
        Vec g;
        a.joint_dynamics(to_vec(q), to_vec(dq), H, C, g);
        return std::make_tuple(MatX(H), MatX(C), VecX(g));
      });

  mod.def("workspace_dynamics",
          [](const MatX& H, const MatX& C, const VecX& g, const MatX& J, const MatX& Jdot) {
            Mat Hx, Cx;
            Vec gx;
            workspace_dynamics(to_mat(H), to_mat(C), to_vec(g), to_mat(J), to_mat(Jdot), Hx, Cx,
                               gx);
            return std::make_tuple(MatX(Hx), MatX(Cx), VecX(gx));
          });

  nb::enum_<Kind>(mod, "Kind")
      .value("fttpnn", Kind::Fttpnn)
      .value("pid", Kind::Pid)
      .value("robust", Kind::Robust)
      .value("ctc", Kind::Ctc);

  nb::class_<ControlSpec>(mod, "ControlSpec")
      .def(nb::init<>())
      .def_rw("kind", &ControlSpec::kind)
      .def_rw("K", &ControlSpec::K)
      .def_rw("Es", &ControlSpec::Es)
      .def_rw("Lambda", &ControlSpec::Lambda)
      .def_rw("A", &ControlSpec::A)
      .def_rw("B", &ControlSpec::B)
      .def_rw("C", &ControlSpec::C)
      .def_rw("width", &ControlSpec::width)
      .def_rw("leakage", &ControlSpec::leakage)
      .def_rw("centres", &ControlSpec::centres)
      .def_rw("transform", &ControlSpec::transform)
      .def_rw("eps_limit", &ControlSpec::eps_limit)
      .def_rw("funnel_a", &ControlSpec::funnel_a)
      .def_rw("funnel_c", &ControlSpec::funnel_c)
      .def_rw("kp", &ControlSpec::kp)
      .def_rw("ki", &ControlSpec::ki)
      .def_rw("kd", &ControlSpec::kd)
      .def_rw("damping", &ControlSpec::damping)
      .def_rw("freeze_limit", &ControlSpec::freeze_limit)
      .def_rw("nullspace_kp", &ControlSpec::nullspace_kp)
      .def_rw("nullspace_kd", &ControlSpec::nullspace_kd)
      .def_rw("nullspace_damping", &ControlSpec::nullspace_damping)
      .def_rw("posture", &ControlSpec::posture);

  nb::class_<Controller>(mod, "Controller")
      .def(
          "__init__",
          [](Controller* c, const ControlSpec& spec, int n, int m, Arm* nominal) {
            new (c) Controller(spec, n, m, nominal);
          },
          "spec"_a, "n"_a, "m"_a, "nominal"_a.none(), nb::keep_alive<1, 5>())
      .def_prop_ro("state", [](const Controller& c) { return c.state(); })
      .def("set_state",
           [](Controller& c, const std::vector<double>& s) {
             if (static_cast<int>(s.size()) != c.state_size())
               throw std::invalid_argument("engine: wrong controller state size");
             c.set_state(s.data());
           })
      .def("sampled",
           [](Controller& c, const VecX& xd, const VecX& dxd, const VecX& ddxd,
              const std::variant<double, VecX>& beta, const std::variant<double, VecX>& beta_dot,
              const VecX& q, const VecX& dq, const VecX& x, const VecX& dx, const MatX& J,
              const MatX& Jdot, double dt) {
             Vec qq = to_vec(q), vv = to_vec(dq), xx = to_vec(x), dd = to_vec(dx), tau;
             Mat jj = to_mat(J), jd = to_mat(Jdot);
             const size_t m = static_cast<size_t>(xd.size());
             const std::vector<double> b = per_coordinate(beta, m);
             const std::vector<double> bd = per_coordinate(beta_dot, m);
             c.sampled(RefPoint{xd.data(), dxd.data(), ddxd.data(), b.data(), bd.data()},
                       Measured{qq, vv, xx, dd, jj, jd}, dt, tau);
             return VecX(tau);
           })
      .def("continuous",
           [](Controller& c, const VecX& xd, const VecX& dxd, const VecX& ddxd,
              const std::variant<double, VecX>& beta, const std::variant<double, VecX>& beta_dot,
              const VecX& q, const VecX& dq, const VecX& x, const VecX& dx, const MatX& J,
              const MatX& Jdot, const std::vector<double>& state) {
             Vec qq = to_vec(q), vv = to_vec(dq), xx = to_vec(x), dd = to_vec(dx), tau;
             Mat jj = to_mat(J), jd = to_mat(Jdot);
             const size_t m = static_cast<size_t>(xd.size());
             const std::vector<double> b = per_coordinate(beta, m);
             const std::vector<double> bd = per_coordinate(beta_dot, m);
             std::vector<double> dstate(state.size(), 0.0);
             c.continuous(RefPoint{xd.data(), dxd.data(), ddxd.data(), b.data(), bd.data()},
                          Measured{qq, vv, xx, dd, jj, jd}, state.data(), tau, dstate.data());
             return std::make_tuple(VecX(tau), dstate);
           })
      .def("nullspace",
           [](const Controller& c, const VecX& q, const VecX& dq, const MatX& J) {
             // the term alone (the Measured's x, dx, Jdot are not read)
             Vec qq = to_vec(q), vv = to_vec(dq), tau = Vec::Zero(q.size()), none;
             Mat jj = to_mat(J), empty;
             c.nullspace(Measured{qq, vv, none, none, jj, empty}, tau);
             return VecX(tau);
           })
      .def_prop_ro("eps", [](const Controller& c) { return VecX(c.eps()); })
      .def_prop_ro("estimates", [](const Controller& c) {
        return std::make_tuple(MatX(c.hx()), MatX(c.cx()), VecX(c.gx()));
      });

  nb::class_<Loop>(mod, "Loop")
      .def(nb::init<>())
      .def_rw("steps", &Loop::steps)
      .def_rw("dt", &Loop::dt)
      .def_rw("substeps", &Loop::substeps)
      .def_rw("model_every", &Loop::model_every)
      .def_rw("max_torque", &Loop::max_torque)
      .def_rw("max_speed", &Loop::max_speed)
      .def_rw("payload_step", &Loop::payload_step)
      .def_prop_rw(
          "damping", [](const Loop& l) { return VecX(l.damping); },
          [](Loop& l, const VecX& v) { l.damping = to_vec(v); })
      .def_prop_rw(
          "torque_limit", [](const Loop& l) { return VecX(l.torque_limit); },
          [](Loop& l, const VecX& v) { l.torque_limit = to_vec(v); })
      .def_prop_rw(
          "rate_limit", [](const Loop& l) { return VecX(l.rate_limit); },
          [](Loop& l, const VecX& v) { l.rate_limit = to_vec(v); })
      .def_prop_rw(
          "stall_torque", [](const Loop& l) { return VecX(l.stall_torque); },
          [](Loop& l, const VecX& v) { l.stall_torque = to_vec(v); })
      .def_prop_rw(
          "no_load_speed", [](const Loop& l) { return VecX(l.no_load_speed); },
          [](Loop& l, const VecX& v) { l.no_load_speed = to_vec(v); })
      .def_rw("lag", &Loop::lag)
      .def_prop_rw(
          "viscous", [](const Loop& l) { return VecX(l.viscous); },
          [](Loop& l, const VecX& v) { l.viscous = to_vec(v); })
      .def_prop_rw(
          "coulomb", [](const Loop& l) { return VecX(l.coulomb); },
          [](Loop& l, const VecX& v) { l.coulomb = to_vec(v); })
      .def_rw("friction_velocity", &Loop::friction_velocity)
      .def_rw("delay", &Loop::delay)
      .def_rw("q_quantum", &Loop::q_quantum);

  nb::class_<Tolerances>(mod, "Tolerances")
      .def(nb::init<>())
      .def_rw("rtol", &Tolerances::rtol)
      .def_rw("atol", &Tolerances::atol)
      .def_rw("max_step", &Tolerances::max_step)
      .def_rw("first_step", &Tolerances::first_step);

  nb::class_<CircleFunnel>(mod, "CircleFunnel")
      .def(nb::init<>())
      .def_rw("centre", &CircleFunnel::centre)
      .def_rw("u", &CircleFunnel::u)
      .def_rw("v", &CircleFunnel::v)
      .def_rw("radius", &CircleFunnel::radius)
      .def_rw("rate", &CircleFunnel::rate)
      .def_rw("phase", &CircleFunnel::phase)
      .def_rw("T", &CircleFunnel::T)
      .def_rw("beta0", &CircleFunnel::beta0)
      .def_rw("beta_inf", &CircleFunnel::beta_inf)
      .def_rw("L1", &CircleFunnel::L1)
      .def_rw("L2", &CircleFunnel::L2)
      .def("at", [](const CircleFunnel& r, double t) {
        const size_t m = r.centre.size();
        std::vector<double> xd(m), dxd(m), ddxd(m);
        double beta = 0.0, beta_dot = 0.0;
        r.at(t, xd.data(), dxd.data(), ddxd.data(), beta, beta_dot);
        return std::make_tuple(xd, dxd, ddxd, beta, beta_dot);
      });

  nb::class_<PySampledRun>(mod, "SampledRun")
      .def(
          "__init__",
          [](PySampledRun* self, Arm* plant, Arm* nominal, Arm* payload,
             const ControlSpec& control, const Loop& loop, Array xd, Array dxd, Array ddxd,
             Array beta, Array beta_dot, Optional beta_rot, Optional beta_rot_dot, Array q,
             Array dq, Array tau, Array x, Array dx, Array hx_true, Array cx_true,
             Array gx_true, Optional tau_cmd, Optional eps, Optional hx_hat, Optional cx_hat,
             Optional gx_hat, Optional q_noise, Optional dq_noise, Optional disturbance,
             const VecX& q0, const VecX& dq0) {
            new (self) PySampledRun();
            const int n = nominal->n(), m = nominal->m();
            const int64_t rows = loop.steps + 1;
            const int64_t model_rows = (rows - 1) / loop.model_every + 1;
            self->grid = GridArrays{xd, dxd, ddxd, beta, beta_dot, beta_rot, beta_rot_dot};
            self->out = OutputArrays{q, dq, tau, x, dx, hx_true, cx_true, gx_true, tau_cmd, eps,
                                     hx_hat, cx_hat, gx_hat};
            self->q_noise = q_noise;
            self->dq_noise = dq_noise;
            self->disturbance = disturbance;
            GridReference ref{rows_of(xd, rows, m, "xd"), rows_of(dxd, rows, m, "dxd"),
                              rows_of(ddxd, rows, m, "ddxd"), rows_of(beta, rows, 1, "beta"),
                              rows_of(beta_dot, rows, 1, "beta_dot"),
                              rows_of(beta_rot, rows, 1, "beta_rot"),
                              rows_of(beta_rot_dot, rows, 1, "beta_rot_dot")};
            Loop l = loop;
            l.q_noise = rows_of(q_noise, rows, n, "q_noise");
            l.dq_noise = rows_of(dq_noise, rows, n, "dq_noise");
            l.disturbance = rows_of(disturbance, rows, n, "disturbance");
            self->run = std::make_unique<SampledRun>(
                plant, nominal, payload, control, ref, l,
                outputs(self->out, rows, model_rows, n, m), to_vec(q0), to_vec(dq0));
          },
          "plant"_a, "nominal"_a, "payload"_a.none(), "control"_a, "loop"_a, "xd"_a, "dxd"_a,
          "ddxd"_a, "beta"_a, "beta_dot"_a, "beta_rot"_a.none(),
          "beta_rot_dot"_a.none(), "q"_a, "dq"_a, "tau"_a, "x"_a, "dx"_a, "hx_true"_a,
          "cx_true"_a, "gx_true"_a, "tau_cmd"_a.none(), "eps"_a.none(), "hx_hat"_a.none(),
          "cx_hat"_a.none(), "gx_hat"_a.none(), "q_noise"_a.none(), "dq_noise"_a.none(),
          "disturbance"_a.none(), "q0"_a, "dq0"_a, nb::keep_alive<1, 2>(),
          nb::keep_alive<1, 3>(), nb::keep_alive<1, 4>())
      .def(
          "advance",
          [](PySampledRun& self, int64_t until) {
            Status s;
            {
              nb::gil_scoped_release release;  // other Python threads may run meanwhile
              s = self.run->advance(until);
            }
            return status_tuple(s);
          },
          "until"_a);

  mod.def(
      "run_continuous",
      [](Arm* plant, Arm* nominal, Arm* payload, double payload_time, const ControlSpec& control,
         const CircleFunnel& ref, const Loop& loop, const Tolerances& tol, Array q, Array dq,
         Array tau, Array x, Array dx, Array hx_true, Array cx_true, Array gx_true,
         Optional tau_cmd, Optional eps, Optional hx_hat, Optional cx_hat, Optional gx_hat,
         const VecX& q0, const VecX& dq0) {
        const int n = nominal->n(), m = nominal->m();
        const int64_t rows = loop.steps + 1;
        const int64_t model_rows = (rows - 1) / loop.model_every + 1;
        OutputArrays arrays{q, dq, tau, x, dx, hx_true, cx_true, gx_true, tau_cmd, eps, hx_hat,
                            cx_hat, gx_hat};
        Outputs out = outputs(arrays, rows, model_rows, n, m);
        Status s;
        {
          nb::gil_scoped_release release;
          s = run_continuous(plant, nominal, payload, payload_time, control, ref, loop, tol, out,
                             to_vec(q0), to_vec(dq0));
        }
        return status_tuple(s);
      },
      "plant"_a, "nominal"_a, "payload"_a.none(), "payload_time"_a, "control"_a, "reference"_a,
      "loop"_a, "tolerances"_a, "q"_a, "dq"_a, "tau"_a, "x"_a, "dx"_a, "hx_true"_a, "cx_true"_a,
      "gx_true"_a, "tau_cmd"_a.none(), "eps"_a.none(), "hx_hat"_a.none(), "cx_hat"_a.none(),
      "gx_hat"_a.none(), "q0"_a, "dq0"_a);
}
