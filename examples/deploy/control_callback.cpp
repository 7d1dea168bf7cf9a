// The exported controller (lyapforce export PROBLEM --format c --out DIR) called from a 1 kHz
// control callback: a libfranka-style torque callback and a ros2_control-style update().
//
// Compiles against the generated header alone: the robot types below are stubs that stand in
// for libfranka's franka::RobotState / franka::Torques and for a ros2_control hardware handle.
// On the real robot, replace the stubs by the library's types; the calls to lf_step stay as
// they are.
//
//   c++ -std=c++17 -Wall -Wextra -Werror -I DIR examples/deploy/control_callback.cpp
//
// Conventions (see the header's comment block): x, xdot in base axes (m, m/s); f is the force
// the arm exerts on the environment, i.e. MINUS the wrist sensor's reading rotated to base
// axes; g = g(x) the gravity in operational space, or 0 when the robot compensates gravity in
// joint space (libfranka does); u is the operational force, tau = J^T u.
//
// Run-time checks (the header's comment block says each policy): lf_step returns a status.
// LF_NONFINITE_INPUT: a NaN or inf input was rejected, the state is untouched and u is the
// previous command; holding is fine for a few samples only, so this example's update() returns
// an error (the controller manager then stops the controller) after kMaxRejected consecutive
// ones. LF_SATURATED: the optional limit u_max clipped u, and the certificate does not cover
// that sample. lf_period_ok flags a callback period outside the tolerance of the exported T;
// nothing rescales the gains.

#include "lyapforce_controller.h"

#include <array>
#include <cmath>
#include <cstdio>

// This example maps u with a 3 x n translational Jacobian: it is for a 3-coordinate export
// (LF_M = 3). A 6-DOF export (LF_M = 6) needs x, xdot from lf_coordinates and tau = J_x^T u with
// the 6 x 6 J_x (docs/deploy.rst, "The whole arm: m = 6").
static_assert(LF_M == 3, "control_callback.cpp is the 3-coordinate example (LF_M = 3); for a 6-DOF export "
                         "use lf_coordinates and J_x as docs/deploy.rst says");

namespace stub {

constexpr int kJoints = 3;  // a 3-DOF stand-in; a 7-DOF arm uses its 3 x 7 translational Jacobian

// --- stand-ins for franka::RobotState / franka::Torques (the fields used here) --------------
struct RobotState {
  std::array<double, 3> position;        // end-effector position, base axes, m
  std::array<double, 3> velocity;        // end-effector linear velocity, m/s
  std::array<double, 3> sensor_force;    // wrist F/T reading (force on the sensor), base axes, N
  std::array<double, 9> jacobian;        // translational Jacobian, row-major 3 x kJoints
};
struct Torques {
  std::array<double, kJoints> tau_J;
};

// --- stand-in for a ros2_control hardware interface handle -----------------------------------
struct Handle {
  double value = 0.0;
  double get_value() const { return value; }
  bool set_value(double v) {
    value = v;
    return true;
  }
};

}  // namespace stub

// One sample of the certified controller: the state lives in the caller, no allocation.
class CertifiedForceController {
 public:
  // Consecutive rejected samples (NaN or inf input) after which the controller gives up: 10 ms at 1 kHz.
  static constexpr int kMaxRejected = 10;

  CertifiedForceController() : params_(*lf_certified_params()) { lf_reset(&state_); }

  // Optional: bound |u_i| (N). While it clips, the running law is not the certified (16).
  void set_output_limit(const double u_max[LF_M]) {
    for (int i = 0; i < LF_M; ++i) params_.u_max[i] = u_max[i];
  }

  // Call once when the controller starts (the set-point ramp starts from the next x).
  void starting() {
    lf_reset(&state_);
    rejected_ = 0;
  }

  // The measured period of this callback against the exported T (reported, never compensated).
  bool period_ok(double dt) const { return lf_period_ok(&params_, dt) != 0; }

  // true once too many consecutive samples were rejected: stop the robot (your fault reaction).
  bool faulted() const { return rejected_ >= kMaxRejected; }

  // tau = J^T u with u from lf_step(x, xdot, f, g); gravity is compensated by the robot (g = 0).
  // Returns lf_step's status.
  int torques(const double x[LF_M], const double xdot[LF_M], const double sensor_force[LF_M],
              const double* jacobian_row_major, int joints, double* tau) {
    double f[LF_M];
    double g[LF_M] = {0.0, 0.0, 0.0};
    double u[LF_M];
    for (int i = 0; i < LF_M; ++i) {
      f[i] = -sensor_force[i];  // the sensor reads the reaction: f = -reading
    }
    const int status = lf_step(&params_, &state_, x, xdot, f, g, u);
    rejected_ = (status & LF_NONFINITE_INPUT) ? rejected_ + 1 : 0;
    for (int j = 0; j < joints; ++j) {
      tau[j] = 0.0;
      for (int i = 0; i < LF_M; ++i) {
        tau[j] += jacobian_row_major[i * joints + j] * u[i];
      }
    }
    return status;
  }

 private:
  lf_params params_;  // a copy of the certified parameters, so that u_max can be set
  lf_state state_;
  int rejected_ = 0;
};

// --- libfranka style: robot.control(callback) calls this every 1 ms --------------------------
stub::Torques franka_style_callback(CertifiedForceController& c, const stub::RobotState& s) {
  stub::Torques out{};
  c.torques(s.position.data(), s.velocity.data(), s.sensor_force.data(), s.jacobian.data(), stub::kJoints,
            out.tau_J.data());
  return out;
}

// --- ros2_control style: the controller manager calls update() at 1 kHz ----------------------
class Ros2StyleController {
 public:
  // return_type update(const rclcpp::Time&, const rclcpp::Duration& period) in the real API
  bool update(const stub::RobotState& s, double period_s, std::array<stub::Handle, stub::kJoints>& effort) {
    double tau[stub::kJoints];
    if (!c_.period_ok(period_s)) ++late_cycles_;  // log it; the certificate is for the exported T
    c_.torques(s.position.data(), s.velocity.data(), s.sensor_force.data(), s.jacobian.data(), stub::kJoints,
               tau);
    if (c_.faulted()) return false;  // return_type::ERROR: the controller manager stops the controller
    for (int j = 0; j < stub::kJoints; ++j) {
      if (!effort[j].set_value(tau[j])) return false;
    }
    return true;
  }
  void on_activate() {
    c_.starting();
    late_cycles_ = 0;
  }
  int late_cycles() const { return late_cycles_; }

 private:
  CertifiedForceController c_;
  int late_cycles_ = 0;
};

int main() {
  stub::RobotState s{};
  s.position = {lf_certified_params()->x_target[0], lf_certified_params()->x_target[1],
                lf_certified_params()->x_target[2]};
  s.jacobian = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  CertifiedForceController c;
  Ros2StyleController ros2;
  std::array<stub::Handle, stub::kJoints> effort{};
  ros2.on_activate();
  const double T = lf_certified_params()->T;
  for (int k = 0; k < 1000; ++k) {  // one simulated second at 1 kHz, arm at rest
    s.sensor_force[2] = k == 500 ? NAN : 0.0;  // one corrupt sensor packet: rejected, u held
    stub::Torques t = franka_style_callback(c, s);
    if (!ros2.update(s, k == 700 ? 2.0 * T : T, effort)) return 1;  // one missed cycle at k = 700
    if (t.tau_J[0] != t.tau_J[0]) return 1;  // NaN check
  }
  if (ros2.late_cycles() != 1) return 2;
  for (int k = 0; k < CertifiedForceController::kMaxRejected; ++k) {  // a sensor that stays broken
    s.sensor_force[2] = NAN;
    if (k + 1 < CertifiedForceController::kMaxRejected && !ros2.update(s, T, effort)) return 3;
  }
  if (ros2.update(s, T, effort)) return 4;  // ... stops the controller
  std::printf("tau = %g %g %g N m\n", effort[0].get_value(), effort[1].get_value(), effort[2].get_value());
  return 0;
}
