// Python bindings of the engine (nanobind): fttpnn_pin.sim.native. The Python side
// (fttpnn_pin.sim.engine.bridge) builds the specs from a pin.Model and a scenario, allocates the
// output arrays and reads them back; this module only runs the loops.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/variant.h>
#include <nanobind/stl/vector.h>

// NumPy's C API for the plugin law's fresh arrays (PyArray_SimpleNew: a fifth of what a call
// of numpy.empty costs); built against NumPy 2's headers, which serve NumPy 1.x too.
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#define PY_ARRAY_UNIQUE_SYMBOL fttpnn_native_ARRAY_API
#include <numpy/arrayobject.h>

#include <array>
#include <cmath>
#include <optional>
#include <set>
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
QVec to_qvec(const VecX& v) {  // a configuration (nq <= 2 kMaxDof)
  if (v.size() > kMaxConfig)
    throw std::invalid_argument("engine: a configuration longer than 2 kMaxDof");
  return QVec(v);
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
  Array q, dq, tau, x, dx;
  Optional hx_true, cx_true, gx_true, tau_cmd, eps, hx_hat, cx_hat, gx_hat;
};

Outputs outputs(const OutputArrays& o, int64_t rows, int64_t model_rows, int n, int m,
                int nq) {
  Outputs out;
  out.q = rows_of(o.q, rows, nq, "q");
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

// A plugin's law in the compiled loop (issue 23): each control period it builds the record
// every controller reads, fttpnn_pin.control.base.Measurement, as
// fttpnn_pin.control.measurement.measure does on the Python loop: fresh arrays for the
// measured q, dq, their kinematics x, dx, J, Jdot and the error e, de (a plugin may keep
// them: nothing writes into them again), row views of the reference for x_d, its
// derivatives and the funnel's bounds, t a row of the reference's t. It calls the plugin's
// own `torque` and does what fttpnn_pin.control.plugins.PluginAdapter.torque does around
// it: an exception goes to the adapter's `failed` (which raises the PluginError), a float64
// array of shape (n,) with finite numbers is taken here, anything else goes to the adapter's
// `checked` (which converts it, or raises the error naming the problem), then `signals`.
// It runs with the GIL held: advance() keeps it for an external law.
class PythonLaw {
 public:
  PythonLaw(nb::object call, nb::object checked, nb::object failed, nb::object signals,
            nb::type_object record, const std::vector<std::string>& fields, nb::object t,
            nb::object xd, nb::object dxd, nb::object ddxd, nb::object beta,
            nb::object beta_dot, int n, int m)
      : call_(std::move(call)),
        checked_(std::move(checked)),
        failed_(std::move(failed)),
        signals_(std::move(signals)),
        record_(std::move(record)),
        reference_{std::move(t), std::move(xd), std::move(dxd), std::move(ddxd),
                   std::move(beta), std::move(beta_dot)},
        n_(n),
        m_(m),
        no_args_(nb::steal(PyTuple_New(0))) {
    // the record's fields, in the order operator() fills them
    static const char* const kFields[] = {"t",  "q",    "dq",   "x",        "dx",
                                          "J",  "Jdot", "xd",   "dxd",      "ddxd",
                                          "beta", "beta_dot", "e", "de"};
    if (fields.size() != std::size(kFields))
      throw std::invalid_argument("engine: the Measurement record's fields changed");
    for (size_t i = 0; i < fields.size(); ++i) {
      if (fields[i] != kFields[i])
        throw std::invalid_argument("engine: the Measurement record's field '" + fields[i] +
                                    "' is not the engine's '" + kFields[i] + "'");
      keys_[i] = nb::steal(PyUnicode_InternFromString(kFields[i]));
    }
  }

  void operator()(int64_t k, const Measured& s, const Vec& e, const Vec& de, Vec& tau) {
    std::array<nb::object, 14> values;
    for (size_t i = 0; i < reference_.size(); ++i) {
      nb::object row = nb::steal(PySequence_GetItem(reference_[i].ptr(), k));
      if (!row.is_valid()) throw nb::python_error();
      // t, q, dq, x, dx, J, Jdot | xd, dxd, ddxd, beta, beta_dot | e, de
      values[i == 0 ? 0 : 6 + i] = std::move(row);
    }
    values[1] = vector(s.q);
    values[2] = vector(s.dq);
    values[3] = vector(s.x);
    values[4] = vector(s.dx);
    values[5] = matrix(s.J);
    values[6] = matrix(s.Jdot);
    values[12] = vector(e);
    values[13] = vector(de);
    // object.__new__ and the fields straight into its __dict__: what the frozen dataclass's
    // __init__ does with object.__setattr__, at a tenth of its 4-5 us
    auto* type = reinterpret_cast<PyTypeObject*>(record_.ptr());
    nb::object record = nb::steal(PyBaseObject_Type.tp_new(type, no_args_.ptr(), nullptr));
    if (!record.is_valid()) throw nb::python_error();
    nb::object dict = nb::steal(PyObject_GenericGetDict(record.ptr(), nullptr));
    if (!dict.is_valid()) throw nb::python_error();
    for (size_t i = 0; i < values.size(); ++i)
      if (PyDict_SetItem(dict.ptr(), keys_[i].ptr(), values[i].ptr()) != 0)
        throw nb::python_error();
    nb::object out;
    try {
      out = call_(record);
    } catch (nb::python_error& error) {
      failed_(error.value(), values[0]);  // raises: thrown on as a new nb::python_error
      throw std::logic_error("engine: the plugin adapter's failed() returned");
    }
    if (!take(out, tau)) {
      nb::object converted = checked_(out, values[0]);  // or it raises the PluginError
      if (!take(converted, tau))
        throw std::logic_error("engine: the plugin adapter's checked() gave no (n,) float64");
    }
    if (!signals_.is_none()) signals_(values[0]);
  }

 private:
  // The torque from `out` when it is a float64 array of shape (n,) with finite numbers (what
  // the adapter's checks let through unchanged); false, and tau untouched, otherwise.
  bool take(const nb::object& out, Vec& tau) const {
    if (!PyArray_Check(out.ptr())) return false;  // the adapter converts it or names why not
    auto* array = reinterpret_cast<PyArrayObject*>(out.ptr());
    if (PyArray_TYPE(array) != NPY_DOUBLE || PyArray_NDIM(array) != 1 ||
        PyArray_DIM(array, 0) != n_ || !PyArray_ISCARRAY_RO(array) ||
        PyArray_ISBYTESWAPPED(array))
      return false;
    const auto* p = static_cast<const double*>(PyArray_DATA(array));
    for (int i = 0; i < n_; ++i)
      if (!std::isfinite(p[i])) return false;
    for (int i = 0; i < n_; ++i) tau[i] = p[i];
    return true;
  }
  // A fresh float64 array of `rows` x `cols` (cols 0: a vector), and where its numbers go.
  double* fresh(npy_intp rows, npy_intp cols, nb::object& array) const {
    npy_intp shape[2] = {rows, cols};
    array = nb::steal(PyArray_SimpleNew(cols == 0 ? 1 : 2, shape, NPY_DOUBLE));
    if (!array.is_valid()) throw nb::python_error();
    return static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(array.ptr())));
  }
  template <typename V>
  nb::object vector(const V& v) const {  // a Vec, or the configuration q (a QVec)
    nb::object array;
    double* p = fresh(v.size(), 0, array);
    for (int i = 0; i < v.size(); ++i) p[i] = v[i];
    return array;
  }
  nb::object matrix(const Mat& a) const {  // Eigen's column-major into numpy's row-major
    nb::object array;
    double* p = fresh(m_, n_, array);
    for (int i = 0; i < m_; ++i)
      for (int j = 0; j < n_; ++j) p[i * n_ + j] = a(i, j);
    return array;
  }

  nb::object call_, checked_, failed_, signals_, record_;
  std::array<nb::object, 6> reference_;  // t, xd, dxd, ddxd, beta, beta_dot (per coordinate)
  int n_, m_;
  nb::object no_args_;
  std::array<nb::object, 14> keys_;
};

// Keeps the arrays alive as long as the run that writes into them.
struct PySampledRun {
  GridArrays grid;
  OutputArrays out;
  Optional q_noise, dq_noise, disturbance;
  nb::object law;  // a PythonLaw, or null (the engine's own law)
  std::unique_ptr<SampledRun> run;
};

nb::tuple status_tuple(const Status& s) {
  return nb::make_tuple(s.code, s.step, s.value, s.time, s.accepted, s.rejected, s.evaluations);
}

}  // namespace

NB_MODULE(native, mod) {
  mod.doc() = "The compiled closed loop of fttpnn-pin (see fttpnn_pin.sim.engine).";
  if (PyArray_ImportNumPyAPI() < 0) throw nb::python_error();
  // the most joints an arm may have here (arm.hpp): a longer arm runs the Python loop
  mod.attr("MAX_DOF") = kMaxDof;
  // a sampled run may leave out the true H_x, C_x, g_x log (None): a run whose file is not
  // kept and that compares no estimate with it (fttpnn_pin.sim.batch)
  mod.attr("TRUE_MODEL_OPTIONAL") = true;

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
      .def_prop_ro("nq", &Arm::nq)
      .def("integrate",
           [](const Arm& a, const VecX& q, const VecX& v) {
             if (q.size() != a.nq() || v.size() != a.n())
               throw std::invalid_argument("engine: integrate needs q (nq) and v (n)");
             QVec out;
             a.integrate(to_qvec(q), to_vec(v), out);
             return VecX(out);
           })
      .def("difference",
           [](const Arm& a, const VecX& q0, const VecX& q1) {
             if (q0.size() != a.nq() || q1.size() != a.nq())
               throw std::invalid_argument("engine: difference needs two configurations (nq)");
             Vec out;
             a.difference(to_qvec(q0), to_qvec(q1), out);
             return VecX(out);
           })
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
             a.kinematics(to_qvec(q), to_vec(dq), x, dx, J, Jd);
             return std::make_tuple(VecX(x), VecX(dx), MatX(J), MatX(Jd));
           })
      .def("aba",
           [](Arm& a, const VecX& q, const VecX& dq, const VecX& tau) {
             Vec ddq;
             a.aba(to_qvec(q), to_vec(dq), to_vec(tau), ddq);
             return VecX(ddq);
           })
      .def("joint_dynamics", [](Arm& a, const VecX& q, const VecX& dq) {
        Mat H, C;
        Vec g;
        a.joint_dynamics(to_qvec(q), to_vec(dq), H, C, g);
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
      .value("ctc", Kind::Ctc)
      .value("external", Kind::External);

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
      .def_rw("implicit", &ControlSpec::implicit)
      .def_rw("inertia_floor", &ControlSpec::inertia_floor)
      .def_rw("filter_inertia", &ControlSpec::filter_inertia)
      .def_rw("filter_gain", &ControlSpec::filter_gain)
      .def_rw("boundary_layer", &ControlSpec::boundary_layer)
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
             QVec qq = to_qvec(q);
             Vec vv = to_vec(dq), xx = to_vec(x), dd = to_vec(dx), tau;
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
             QVec qq = to_qvec(q);
             Vec vv = to_vec(dq), xx = to_vec(x), dd = to_vec(dx), tau;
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
             QVec qq = to_qvec(q);
             Vec vv = to_vec(dq), tau = Vec::Zero(dq.size()), none;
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
      .def_rw("kind", &CircleFunnel::kind)
      .def_rw("start", &CircleFunnel::start)
      .def_rw("goal", &CircleFunnel::goal)
      .def_rw("move_time", &CircleFunnel::move_time)
      .def_rw("amplitudes", &CircleFunnel::amplitudes)
      .def_rw("rates", &CircleFunnel::rates)
      .def_rw("phases", &CircleFunnel::phases)
      .def_rw("breaks", &CircleFunnel::breaks)
      .def_rw("coefficients", &CircleFunnel::coefficients)
      .def_rw("order", &CircleFunnel::order)
      .def_rw("T", &CircleFunnel::T)
      .def_rw("beta0", &CircleFunnel::beta0)
      .def_rw("beta_inf", &CircleFunnel::beta_inf)
      .def_rw("L1", &CircleFunnel::L1)
      .def_rw("L2", &CircleFunnel::L2)
      .def("at", [](const CircleFunnel& r, double t) {
        const size_t m = r.dim();
        std::vector<double> xd(m), dxd(m), ddxd(m);
        double beta = 0.0, beta_dot = 0.0;
        r.at(t, xd.data(), dxd.data(), ddxd.data(), beta, beta_dot);
        return std::make_tuple(xd, dxd, ddxd, beta, beta_dot);
      });

  nb::class_<PythonLaw>(mod, "PythonLaw")
      .def(nb::init<nb::object, nb::object, nb::object, nb::object, nb::type_object,
                    const std::vector<std::string>&, nb::object, nb::object, nb::object,
                    nb::object, nb::object, nb::object, int, int>(),
           "call"_a, "checked"_a, "failed"_a, "signals"_a.none(), "record"_a, "fields"_a,
           "t"_a, "xd"_a, "dxd"_a, "ddxd"_a, "beta"_a, "beta_dot"_a, "n"_a, "m"_a);

  nb::class_<PySampledRun>(mod, "SampledRun")
      .def(
          "__init__",
          [](PySampledRun* self, Arm* plant, Arm* nominal, Arm* payload,
             const ControlSpec& control, const Loop& loop, Array xd, Array dxd, Array ddxd,
             Array beta, Array beta_dot, Optional beta_rot, Optional beta_rot_dot, Array q,
             Array dq, Array tau, Array x, Array dx, Optional hx_true, Optional cx_true,
             Optional gx_true, Optional tau_cmd, Optional eps, Optional hx_hat, Optional cx_hat,
             Optional gx_hat, Optional q_noise, Optional dq_noise, Optional disturbance,
             const VecX& q0, const VecX& dq0, nb::object law) {
            new (self) PySampledRun();
            const int n = nominal->n(), m = nominal->m();
            const int64_t rows = loop.steps + 1;
            const int64_t model_rows = (rows - 1) / loop.model_every + 1;
            if (!hx_true != !cx_true || !hx_true != !gx_true || (!hx_true && hx_hat))
              throw std::invalid_argument(
                  "engine: the true model log is Hx_true, Cx_true and gx_true or none of them, "
                  "and none only for a run without estimates");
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
            ExternalLaw external;
            if (!law.is_none()) {
              external = std::ref(*nb::cast<PythonLaw*>(law));  // self->law keeps it alive
              self->law = law;
            }
            self->run = std::make_unique<SampledRun>(
                plant, nominal, payload, control, ref, l,
                outputs(self->out, rows, model_rows, n, m, nominal->nq()), to_qvec(q0),
                to_vec(dq0),
                std::move(external));
          },
          "plant"_a, "nominal"_a, "payload"_a.none(), "control"_a, "loop"_a, "xd"_a, "dxd"_a,
          "ddxd"_a, "beta"_a, "beta_dot"_a, "beta_rot"_a.none(),
          "beta_rot_dot"_a.none(), "q"_a, "dq"_a, "tau"_a, "x"_a, "dx"_a, "hx_true"_a.none(),
          "cx_true"_a.none(), "gx_true"_a.none(), "tau_cmd"_a.none(), "eps"_a.none(),
          "hx_hat"_a.none(), "cx_hat"_a.none(), "gx_hat"_a.none(), "q_noise"_a.none(),
          "dq_noise"_a.none(), "disturbance"_a.none(), "q0"_a, "dq0"_a, "law"_a = nb::none(),
          nb::keep_alive<1, 2>(), nb::keep_alive<1, 3>(), nb::keep_alive<1, 4>())
      .def(
          "advance",
          [](PySampledRun& self, int64_t until) {
            Status s;
            if (self.law.is_valid()) {  // a Python law runs every period: the GIL stays
              s = self.run->advance(until);
            } else {
              nb::gil_scoped_release release;  // other Python threads may run meanwhile
              s = self.run->advance(until);
            }
            return status_tuple(s);
          },
          "until"_a);

  // Issue 34: runs of the engine's own laws, each to its end, on `threads` threads with the
  // GIL released (engine.hpp, run_batch). The calling thread checks Python's signals every
  // `poll` seconds: a Ctrl-C pauses every run within a period and raises KeyboardInterrupt
  // here. Returns per run (code, step, value, time, accepted, rejected, evaluations, wall).
  mod.def(
      "run_batch",
      [](const nb::list& items, int threads, double poll) {
        std::vector<SampledRun*> runs;
        std::set<const PySampledRun*> seen;
        for (nb::handle item : items) {
          PySampledRun* run = nb::cast<PySampledRun*>(item);
          if (run->law.is_valid() || run->run->external())
            throw std::invalid_argument(
                "engine: a batch runs the engine's own laws; a plugin's run takes advance()");
          if (!seen.insert(run).second)
            throw std::invalid_argument("engine: a run appears twice in the batch");
          runs.push_back(run->run.get());
        }
        if (threads < 1) throw std::invalid_argument("engine: a batch needs threads >= 1");
        std::vector<Status> statuses;
        std::vector<double> walls;
        std::vector<std::exception_ptr> errors;
        bool stopped = false;
        {
          nb::gil_scoped_release release;
          stopped = run_batch(
              runs, threads,
              [] {
                nb::gil_scoped_acquire acquire;  // a signal's Python handler runs here
                return PyErr_CheckSignals() != 0;
              },
              poll, statuses, walls, errors);
        }
        if (stopped) throw nb::python_error();  // the handler's exception (KeyboardInterrupt)
        for (const auto& error : errors)
          if (error) std::rethrow_exception(error);
        nb::list out;
        for (size_t i = 0; i < statuses.size(); ++i) {
          const Status& s = statuses[i];
          out.append(nb::make_tuple(s.code, s.step, s.value, s.time, s.accepted, s.rejected,
                                    s.evaluations, walls[i]));
        }
        return out;
      },
      "runs"_a, "threads"_a, "poll"_a = 0.01);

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
        Outputs out = outputs(arrays, rows, model_rows, n, m, nominal->nq());
        Status s;
        {
          nb::gil_scoped_release release;
          s = run_continuous(plant, nominal, payload, payload_time, control, ref, loop, tol, out,
                             to_qvec(q0), to_vec(dq0));
        }
        return status_tuple(s);
      },
      "plant"_a, "nominal"_a, "payload"_a.none(), "payload_time"_a, "control"_a, "reference"_a,
      "loop"_a, "tolerances"_a, "q"_a, "dq"_a, "tau"_a, "x"_a, "dx"_a, "hx_true"_a, "cx_true"_a,
      "gx_true"_a, "tau_cmd"_a.none(), "eps"_a.none(), "hx_hat"_a.none(), "cx_hat"_a.none(),
      "gx_hat"_a.none(), "q0"_a, "dq0"_a);
}
