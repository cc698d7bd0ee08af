// The controller's dynamics terms from Pinocchio's C++ API, in one call per 1 kHz step.
//
// progauto.dynamics builds the arm's model with Pinocchio's Python bindings
// (buildModelFromMJCF, buildReducedModel) and hands its joints, placements, inertias,
// armature, tool frame and gravity to pa_pin_new, which rebuilds the same model here with
// the same joint types. pa_pin_compute then runs exactly the sequence of
// progauto.dynamics.Dynamics.compute's Python calls (computeJointJacobiansTimeVariation,
// updateFramePlacement, crba (LOCAL convention, the Python default),
// computeCoriolisMatrix, computeGeneralizedGravity, getFrameJacobian and
// getFrameJacobianTimeVariation in LOCAL_WORLD_ALIGNED), without the Python call overhead
// (Dynamics.compute alone: about 10 us here against 30-39 us through the bindings,
// benches/native_dynamics_ab.py). The Python side
// checks on construction that the two agree (bit for bit on the shipped models).
//
// Header-only use of Pinocchio (no template instantiation library is linked), so this file
// depends on Pinocchio's and Eigen's headers at build time only (build.rs).
//
// Nothing here throws across the C boundary (every function is noexcept): pa_pin_new catches
// and reports, pa_pin_compute does not allocate (Data is allocated once) and takes arrays of
// the sizes pa_pin_nv gives, so Pinocchio's size checks cannot fire.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <Eigen/Geometry>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

namespace pin = pinocchio;

namespace {

using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Terms {
  pin::Model model;
  pin::Data data;
  pin::FrameIndex frame;
  pin::Data::Matrix6x J;
  pin::Data::Matrix6x Jdot;
  double quat_prev[4];  // (0, 0, 0, 0): no sign preference for the first call

  explicit Terms(const pin::Model& m, pin::FrameIndex f)
      : model(m), data(m), frame(f), J(6, m.nv), Jdot(6, m.nv), quat_prev{0, 0, 0, 0} {}
};

void report(char* err, std::size_t len, const std::string& msg) {
  if (err != nullptr && len > 0) {
    std::snprintf(err, len, "%s", msg.c_str());
  }
}

pin::SE3 se3(const double* p) {
  // 12 numbers: the rotation row-major, then the translation.
  Eigen::Matrix3d r;
  r << p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8];
  return pin::SE3(r, Eigen::Vector3d(p[9], p[10], p[11]));
}

}  // namespace

extern "C" {

// Joint kinds (what progauto.dynamics reads off JointModel.shortname()).
// 0, 1, 2: RX, RY, RZ; 3: RevoluteUnaligned (axis); 4, 5, 6: PX, PY, PZ;
// 7: PrismaticUnaligned (axis).
//
// Per joint i (1-based in Pinocchio, 0-based here): parents[i] (0 = the universe),
// kinds[i], axes[3 i..], placements[12 i..] (jointPlacements), inertias[13 i..]
// (mass, lever (3), rotational inertia about the lever, row-major (9)), one armature per
// velocity (every kind has nv = 1). The tool frame: its parent joint (1-based) and
// placement (12). gravity: the spatial gravity [linear; angular] (6).
// Returns an opaque handle, or null with a message in err.
void* pa_pin_new(std::int32_t njoints, const std::int32_t* parents, const std::int32_t* kinds,
                 const double* axes, const double* placements, const double* inertias,
                 const double* armature, std::int32_t frame_joint,
                 const double* frame_placement, const double* gravity, char* err,
                 std::size_t errlen) noexcept {
  try {
    pin::Model m;
    for (std::int32_t i = 0; i < njoints; ++i) {
      const pin::JointIndex parent = static_cast<pin::JointIndex>(parents[i]);
      const pin::SE3 placement = se3(placements + 12 * i);
      const Eigen::Vector3d axis(axes[3 * i], axes[3 * i + 1], axes[3 * i + 2]);
      const std::string name = "j" + std::to_string(i + 1);
      if (parents[i] < 0 || parents[i] > i) {
        report(err, errlen, "joint " + std::to_string(i + 1) + " has parent " +
                                std::to_string(parents[i]) + ", not an earlier joint");
        return nullptr;
      }
      pin::JointIndex id;
      switch (kinds[i]) {
        case 0: id = m.addJoint(parent, pin::JointModelRX(), placement, name); break;
        case 1: id = m.addJoint(parent, pin::JointModelRY(), placement, name); break;
        case 2: id = m.addJoint(parent, pin::JointModelRZ(), placement, name); break;
        case 3: id = m.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), placement, name); break;
        case 4: id = m.addJoint(parent, pin::JointModelPX(), placement, name); break;
        case 5: id = m.addJoint(parent, pin::JointModelPY(), placement, name); break;
        case 6: id = m.addJoint(parent, pin::JointModelPZ(), placement, name); break;
        case 7: id = m.addJoint(parent, pin::JointModelPrismaticUnaligned(axis), placement, name); break;
        default:
          report(err, errlen, "joint " + std::to_string(i + 1) + " has an unsupported kind " +
                                  std::to_string(kinds[i]));
          return nullptr;
      }
      const double* in = inertias + 13 * i;
      Eigen::Matrix3d rot;
      rot << in[4], in[5], in[6], in[7], in[8], in[9], in[10], in[11], in[12];
      // Set the inertia directly (appendBodyToJoint would add it to the joint's, which is
      // zero here, in floating point: the same; this keeps the values bit-exact).
      m.inertias[id] = pin::Inertia(in[0], Eigen::Vector3d(in[1], in[2], in[3]), rot);
    }
    for (int k = 0; k < m.nv; ++k) {
      m.armature[k] = armature[k];
    }
    if (frame_joint < 0 || frame_joint > njoints) {
      report(err, errlen, "tool frame's joint " + std::to_string(frame_joint) + " out of range");
      return nullptr;
    }
    // append_inertia = false: adding the frame's zero inertia to its joint's would rescale
    // the joint's lever by mass * (1 / mass), not exactly 1 in floating point.
    const pin::FrameIndex f = m.addFrame(
        pin::Frame("tool", static_cast<pin::JointIndex>(frame_joint), se3(frame_placement),
                   pin::OP_FRAME),
        false);
    m.gravity = pin::Motion(Eigen::Vector3d(gravity[0], gravity[1], gravity[2]),
                            Eigen::Vector3d(gravity[3], gravity[4], gravity[5]));
    return new Terms(m, f);
  } catch (const std::exception& e) {
    report(err, errlen, e.what());
  } catch (...) {
    report(err, errlen, "unknown C++ exception");
  }
  return nullptr;
}

void pa_pin_free(void* handle) noexcept { delete static_cast<Terms*>(handle); }

std::int32_t pa_pin_nv(const void* handle) noexcept {
  return static_cast<const Terms*>(handle)->model.nv;
}

// One update at (q, qd), both nv long. Outputs, row-major: M (nv x nv, symmetric; crba
// fills the upper triangle, mirrored here), C (nv x nv), g (nv), J and Jdot (6 x nv, rows
// [linear; angular], LOCAL_WORLD_ALIGNED at the tool frame), p (3), quat (4, [w, x, y, z],
// the sign continuous with the previous call's).
void pa_pin_compute(void* handle, const double* q, const double* qd, double* M, double* C,
                    double* g, double* J, double* Jdot, double* p, double* quat) noexcept {
  Terms& t = *static_cast<Terms*>(handle);
  const pin::Model& m = t.model;
  pin::Data& d = t.data;
  const int nv = m.nv;
  Eigen::Map<const Eigen::VectorXd> qv(q, nv), qdv(qd, nv);
  pin::computeJointJacobiansTimeVariation(m, d, qv, qdv);
  pin::updateFramePlacement(m, d, t.frame);
  pin::crba(m, d, qv, pin::Convention::LOCAL);
  pin::computeCoriolisMatrix(m, d, qv, qdv);
  pin::computeGeneralizedGravity(m, d, qv);
  // getFrameJacobian* add into their output: cleared first (as the Python binding does).
  t.J.setZero();
  t.Jdot.setZero();
  pin::getFrameJacobian(m, d, t.frame, pin::LOCAL_WORLD_ALIGNED, t.J);
  pin::getFrameJacobianTimeVariation(m, d, t.frame, pin::LOCAL_WORLD_ALIGNED, t.Jdot);

  Eigen::Map<RowMat> Mo(M, nv, nv), Co(C, nv, nv), Jo(J, 6, nv), Jdo(Jdot, 6, nv);
  Mo = d.M.selfadjointView<Eigen::Upper>();
  Co = d.C;
  Jo = t.J;
  Jdo = t.Jdot;
  Eigen::Map<Eigen::VectorXd>(g, nv) = d.g;
  const pin::SE3& oMf = d.oMf[t.frame];
  p[0] = oMf.translation()[0];
  p[1] = oMf.translation()[1];
  p[2] = oMf.translation()[2];
  // As pinocchio.SE3ToXYZQUAT: Eigen's quaternion of the rotation matrix.
  const Eigen::Quaterniond e(oMf.rotation());
  double w = e.w(), x = e.x(), y = e.y(), z = e.z();
  const double* pr = t.quat_prev;
  if (pr[0] * w + pr[1] * x + pr[2] * y + pr[3] * z < 0.0) {
    w = -w;
    x = -x;
    y = -y;
    z = -z;
  }
  t.quat_prev[0] = quat[0] = w;
  t.quat_prev[1] = quat[1] = x;
  t.quat_prev[2] = quat[2] = y;
  t.quat_prev[3] = quat[3] = z;
}

// Forget the sign preference of the quaternion (the next call takes Eigen's sign).
void pa_pin_reset_sign(void* handle) noexcept {
  double* pr = static_cast<Terms*>(handle)->quat_prev;
  pr[0] = pr[1] = pr[2] = pr[3] = 0.0;
}

}  // extern "C"
