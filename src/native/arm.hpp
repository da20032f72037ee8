// The arm, as the engine sees it: Pinocchio's model of the URDF, behind a small interface.
//
// Only arm.cpp includes Pinocchio (its templates are what takes a compiler long); every other
// translation unit sees this header and Eigen. The model is rebuilt here from the Python
// side's pin.Model, joint by joint (fttpnn_pin.sim.native_arm reads it out), with a joint
// collection that holds the 1-DOF revolute joints the package accepts: the same algorithms,
// a fraction of the instantiations. tests/test_native.py pins every call to pin.* on random
// states.
#pragma once

#include <Eigen/Core>

#include <memory>
#include <vector>

namespace fttpnn {

constexpr int kMaxDof = 6;
using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxDof, 1>;
using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxDof, kMaxDof>;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// One joint of the kinematic tree (index j >= 1 in Pinocchio's numbering).
struct JointSpec {
  int parent = 0;       // parent joint index (0: the universe)
  int type = 2;         // 0 RX, 1 RY, 2 RZ, 3 revolute about `axis`
  Vec3 axis = Vec3::UnitZ();
  Mat3 rotation = Mat3::Identity();  // placement in the parent joint's frame
  Vec3 translation = Vec3::Zero();
  double mass = 0.0;                 // the body the joint carries: mass [kg],
  Vec3 lever = Vec3::Zero();         // centre of mass in the joint frame [m],
  Mat3 inertia = Mat3::Zero();       // rotational inertia about the centre of mass [kg m^2]
  double armature = 0.0;             // rotor inertia on the joint axis [kg m^2]
};

struct ArmSpec {
  std::vector<JointSpec> joints;
  int tip_parent = 1;  // the controlled frame: its parent joint and placement
  Mat3 tip_rotation = Mat3::Identity();
  Vec3 tip_translation = Vec3::Zero();
  Vec3 gravity = Vec3(0.0, 0.0, -9.81);
  std::vector<int> rows;  // world axes (0 x, 1 y, 2 z) forming the workspace coordinates
};

class Arm {
 public:
  explicit Arm(const ArmSpec& spec);
  ~Arm();
  Arm(Arm&&) noexcept;
  Arm& operator=(Arm&&) noexcept;

  int n() const { return n_; }
  int m() const { return static_cast<int>(rows_.size()); }

  // Tip position, velocity, Jacobian and its time variation in the workspace rows, as
  // fttpnn_pin.model.arm.Arm.kinematics (LOCAL_WORLD_ALIGNED).
  void kinematics(const Vec& q, const Vec& dq, Vec& x, Vec& dx, Mat& J, Mat& Jdot);
  // Joint accelerations under joint torques: pinocchio::aba.
  void aba(const Vec& q, const Vec& dq, const Vec& tau, Vec& ddq);
  // The true H (symmetrised crba), C (dH = C + C^T) and g, as Arm.joint_dynamics.
  void joint_dynamics(const Vec& q, const Vec& dq, Mat& H, Mat& C, Vec& g);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int n_ = 0;
  std::vector<int> rows_;
};

// Hx, Cx, gx of eqs. (51)-(53) from joint-space H, C, g and the square J, Jdot.
void workspace_dynamics(const Mat& H, const Mat& C, const Vec& g, const Mat& J,
                        const Mat& Jdot, Mat& Hx, Mat& Cx, Vec& gx);

}  // namespace fttpnn
