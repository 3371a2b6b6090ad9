// Inverse kinematics of one frame on the kinematic chain of world.hpp: the compiled form of
// `regrasp.kinematics` (damped least squares from one start, Cartesian straight-line paths)
// and of `regrasp.straight`'s pose follower (step halving, a null-space pull toward a
// reference). Python keeps the choices (which starts, which seeds, what to accept); the
// Newton iterations, a few hundred per solve, run here.
//
// The frame is `bodies[body] * body_frame` (the grasp frame: the end effector's parent
// joint, its placement times T_ee_grasp). Errors are world-aligned: the position error of
// the frame's origin and the rotation vector log(R_target R^T), against the world-aligned
// Jacobian of that origin, so the tolerances are plain metres and radians.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "world.hpp"

namespace regrasp {

struct IkParams {
  double tol_m = 1e-4;         // accepted position error (m)
  double tol_rad = 1e-3;       // accepted orientation error (rad)
  double damping = 1e-6;       // Levenberg-Marquardt damping on J J^T
  double max_step = 0.5;       // largest change of any joint per Newton step
  int max_iterations = 100;    // Newton steps per start
};

inline Vec3 rotation_log(const Mat3& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

inline Mat3 rotation_exp(const Vec3& w) {
  const double a = w.norm();
  if (a < 1e-15) return Mat3::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// The straight follower's settings (`PoseIk::follow`).
struct FollowParams {
  int iterations = 30;            // Newton steps at most
  double damping = 1e-6;          // on J J^T
  double pull = 0.5;              // gain of the null-space pull toward the reference
  int null_rounds = 4;            // null-space steps once within tolerance
  double tol_m = 1e-5, tol_rad = 1e-4;
  double max_newton_step = 0.1;   // largest joint change of a Newton step
  double null_step = 0.0125;      // largest joint change of a null-space step
};

// Status of `PoseIk::cartesian` (and of `walk`).
enum CartesianStatus : int { CARTESIAN_OK = 0, CARTESIAN_NO_IK = 1, CARTESIAN_JUMP = 2 };

class PoseIk {
 public:
  Chain chain;
  int body = 0;
  Tf body_frame;
  std::vector<double> lower, upper;
  std::vector<char> continuous;

  int nq() const { return chain.nq; }

  Tf frame(const double* q, std::vector<Tf>& bodies) const {
    chain.forward(q, 0.0, bodies);
    return bodies[body] * body_frame;
  }

  // e = (position error, rotation vector), world-aligned; returns the frame.
  Tf error(const double* q, const Tf& target, std::vector<Tf>& bodies, Eigen::Matrix<double, 6, 1>& e) const {
    const Tf g = frame(q, bodies);
    e.head<3>() = target.p - g.p;
    e.tail<3>() = rotation_log(target.R * g.R.transpose());
    return g;
  }

  void jacobian(const std::vector<Tf>& bodies, const Tf& g, Eigen::MatrixXd& J, std::vector<double>& flat) const {
    const int n = nq();
    flat.resize(6 * n);
    chain.point_jacobian(bodies, body, g.p, flat.data());
    J.resize(6, n);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < n; ++c) J(r, c) = flat[r * n + c];
  }

  static bool converged(const Eigen::Matrix<double, 6, 1>& e, double tol_m, double tol_rad) {
    return e.head<3>().norm() < tol_m && e.tail<3>().norm() < tol_rad;
  }

  void clip(double* q) const {
    for (int i = 0; i < nq(); ++i) q[i] = std::min(std::max(q[i], lower[i]), upper[i]);
  }

  // Damped least squares from q (in place): bounded joints stop at their limits, continuous
  // ones are wrapped into [-pi, pi). True when within tolerance (checked before each step).
  bool solve(const Tf& target, double* q, const IkParams& s) const {
    const int n = nq();
    std::vector<Tf> bodies;
    std::vector<double> flat;
    Eigen::MatrixXd J;
    Eigen::Matrix<double, 6, 1> e;
    for (int it = 0; it < s.max_iterations; ++it) {
      const Tf g = error(q, target, bodies, e);
      if (converged(e, s.tol_m, s.tol_rad)) return true;
      jacobian(bodies, g, J, flat);
      Eigen::Matrix<double, 6, 6> A = J * J.transpose();
      A.diagonal().array() += s.damping;
      Eigen::VectorXd dq = J.transpose() * A.ldlt().solve(e);
      const double biggest = dq.cwiseAbs().maxCoeff();
      if (biggest > s.max_step) dq *= s.max_step / biggest;
      for (int i = 0; i < n; ++i) {
        double v = q[i] + dq(i);
        if (continuous[i]) {
          v = v + M_PI;
          v = v - 2.0 * M_PI * std::floor(v / (2.0 * M_PI)) - M_PI;
        } else {
          v = std::min(std::max(v, lower[i]), upper[i]);
        }
        q[i] = v;
      }
    }
    return false;
  }

  // The straight-motion follower: from q_from (clipped), Newton steps that never let the
  // error grow (up to 5 halvings, each step at most max_newton_step per joint), then, once
  // within tolerance, `null_rounds` null-space steps toward q_ref (each at most null_step per
  // joint) re-converged after each. True with q when within 10x the tolerance at the end.
  bool follow(const Tf& target, const double* q_from, const double* q_ref, double* q, const FollowParams& f) const {
    const int iterations = f.iterations, null_rounds = f.null_rounds;
    const double damping = f.damping, pull = f.pull, tol_m = f.tol_m, tol_rad = f.tol_rad;
    const double max_newton_step = f.max_newton_step, null_step = f.null_step;
    const int n = nq();
    std::vector<Tf> bodies;
    std::vector<double> flat, trial(n);
    Eigen::MatrixXd J;
    Eigen::Matrix<double, 6, 1> e, e1;
    for (int i = 0; i < n; ++i) q[i] = q_from[i];
    clip(q);
    Tf g = error(q, target, bodies, e);
    int nulls = 0;
    for (int it = 0; it < iterations; ++it) {
      jacobian(bodies, g, J, flat);
      Eigen::Matrix<double, 6, 6> A = J * J.transpose();
      A.diagonal().array() += damping;
      const Eigen::MatrixXd pinv = J.transpose() * A.inverse();
      if (converged(e, tol_m, tol_rad)) {
        if (nulls >= null_rounds) return true;
        ++nulls;
        Eigen::VectorXd toward(n);
        for (int i = 0; i < n; ++i) toward(i) = pull * (q_ref[i] - q[i]);
        Eigen::VectorXd step = toward - pinv * (J * toward);
        const double biggest = step.cwiseAbs().maxCoeff();
        if (biggest < 1e-5) return true;
        if (biggest > null_step) step *= null_step / biggest;
        for (int i = 0; i < n; ++i) q[i] += step(i);
        clip(q);
        g = error(q, target, bodies, e);
        continue;
      }
      Eigen::VectorXd dq = pinv * e;
      const double biggest = dq.cwiseAbs().maxCoeff();
      if (biggest > max_newton_step) dq *= max_newton_step / biggest;
      const double norm0 = e.norm();
      bool better = false;
      Tf g1;
      for (int halving = 0; halving < 5; ++halving) {
        for (int i = 0; i < n; ++i) trial[i] = q[i] + dq(i);
        clip(trial.data());
        g1 = error(trial.data(), target, bodies, e1);
        if (e1.norm() < norm0) { better = true; break; }
        dq *= 0.5;
      }
      if (!better) return false;
      for (int i = 0; i < n; ++i) q[i] = trial[i];
      e = e1;
      g = g1;
    }
    return e.head<3>().norm() < 10 * tol_m && e.tail<3>().norm() < 10 * tol_rad;
  }

  // Solve poses at t = k/steps, k = 1..steps, each from the last waypoint: `solve(t, from,
  // q)` fills q. Where the joints move more than max_joint_step, the pose halfway since the
  // last waypoint is solved first, down to steps of 1/(steps 2^max_bisect); what still
  // jumps is kept up to `keep_jump` and fails above it. The waypoints (row-major, q0 first)
  // go to `out`; on a failure `t_fail` is where (no solution) or the jump, and `step` its k.
  template <class Solve>
  int walk(const double* q0, int steps, int max_bisect, double max_joint_step, double keep_jump, Solve solve,
           std::vector<double>& out, double& t_fail, int& step) const {
    const int n = nq();
    out.assign(q0, q0 + n);
    std::vector<double> q(n), last(n), pending;
    double t_prev = 0.0;
    for (int k = 1; k <= steps; ++k) {
      pending.assign(1, (double)k / steps);
      while (!pending.empty()) {
        const double t = pending.back();
        std::copy(out.end() - n, out.end(), last.begin());
        if (!solve(t, last.data(), q.data())) {
          t_fail = t;
          step = k;
          return CARTESIAN_NO_IK;
        }
        double jump = 0.0;
        for (int i = 0; i < n; ++i) jump = std::max(jump, std::abs(q[i] - last[i]));
        if (jump > max_joint_step && (t - t_prev) * steps > 1.0 / (double)(1 << max_bisect)) {
          pending.push_back(0.5 * (t_prev + t));
          continue;
        }
        if (jump > keep_jump) {
          t_fail = jump;
          step = k;
          return CARTESIAN_JUMP;
        }
        out.insert(out.end(), q.begin(), q.end());
        t_prev = t;
        pending.pop_back();
      }
    }
    return CARTESIAN_OK;
  }

  // The follower along a straight object motion (`regrasp.straight._follow`): the object
  // at T0 moves by dp (world) while turning by dyaw about the world z axis, uniformly; the
  // frame holds it through `object_frame` (the frame in the object's frame). Each pose is
  // solved with the null-space pull toward the straight joint-space blend of q0 and q1; a
  // step whose joints still jump after max_bisect halvings fails, and the path must end
  // within max_joint_step of q1, which becomes its last waypoint. True with the waypoints.
  bool follow_line(const double* q0, const double* q1, const Tf& T0, const Vec3& dp, double dyaw,
                   const Tf& object_frame, int steps, int max_bisect, double max_joint_step, const FollowParams& f,
                   std::vector<double>& out) const {
    const int n = nq();
    std::vector<double> ref(n);
    auto solve = [&](double t, const double* from, double* q) {
      for (int i = 0; i < n; ++i) ref[i] = q0[i] + t * (q1[i] - q0[i]);
      const Tf pose{Eigen::AngleAxisd(dyaw * t, Vec3::UnitZ()).toRotationMatrix() * T0.R, T0.p + t * dp};
      return follow(pose * object_frame, from, ref.data(), q, f);
    };
    double where = 0.0;
    int step = 0;
    if (walk(q0, steps, max_bisect, max_joint_step, max_joint_step, solve, out, where, step) != CARTESIAN_OK)
      return false;
    double off = 0.0;
    for (int i = 0; i < n; ++i) off = std::max(off, std::abs(out[out.size() - n + i] - q1[i]));
    if (off > max_joint_step) return false;
    std::copy(q1, q1 + n, out.end() - n);
    return true;
  }

  // A joint path that moves the frame along a straight line (and a uniform rotation) from
  // its pose at q0 to `goal`: waypoints at most step_m / step_rad apart in the task space;
  // where the joints move more than max_joint_step between two solved poses, the pose
  // halfway is solved too (up to 4 halvings); a jump over 4 max_joint_step fails. The
  // waypoints (row-major, q0 first) go to `out`; `where` gets the fraction of the way (no
  // IK) or the jump (rad or m) and `step` the step index of a failure.
  int cartesian(const double* q0, const Tf& goal, double step_m, double step_rad, double max_joint_step,
                const IkParams& s, std::vector<double>& out, double& where, int& step, int& steps) const {
    const int n = nq();
    std::vector<Tf> bodies;
    const Tf T0 = frame(q0, bodies);
    const Vec3 w = rotation_log(T0.R.transpose() * goal.R);
    const Vec3 dp = goal.p - T0.p;
    steps = std::max(1, (int)std::ceil(std::max(dp.norm() / step_m, w.norm() / step_rad)));
    auto solve = [&](double t, const double* from, double* q) {
      std::copy(from, from + n, q);
      return this->solve(Tf{T0.R * rotation_exp(w * t), T0.p + dp * t}, q, s);
    };
    return walk(q0, steps, 4, max_joint_step, 4 * max_joint_step, solve, out, where, step);
  }
};

}  // namespace regrasp
