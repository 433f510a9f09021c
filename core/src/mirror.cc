#include "posecast/core/mirror.h"

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <optional>
#include <utility>

#include "absl/status/status.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/str_cat.h"

namespace posecast {
namespace {

// Words that mark a side anywhere in a name, longest first, each with its partner.
constexpr std::array<std::pair<std::string_view, std::string_view>, 6> kSideWords = {{
    {"Left", "Right"},
    {"Right", "Left"},
    {"left", "right"},
    {"right", "left"},
    {"LEFT", "RIGHT"},
    {"RIGHT", "LEFT"},
}};
// Suffixes (`Hand_L`, `hand.l`) and one-letter prefixes (`lfemur`, `L_Hand`).
constexpr std::array<std::pair<std::string_view, std::string_view>, 8> kSideSuffixes = {{
    {"_L", "_R"},
    {"_R", "_L"},
    {"_l", "_r"},
    {"_r", "_l"},
    {".L", ".R"},
    {".R", ".L"},
    {".l", ".r"},
    {".r", ".l"},
}};
constexpr std::array<std::pair<char, char>, 4> kSidePrefixes = {{
    {'l', 'r'},
    {'r', 'l'},
    {'L', 'R'},
    {'R', 'L'},
}};

// The signed permutation `k` is within `tolerance` of, as (row → column, sign); nullopt when it
// is not one.
struct SignedPermutation {
  std::array<int, 3> column;
  std::array<double, 3> sign;
};
std::optional<SignedPermutation> AsSignedPermutation(const Eigen::Matrix3d& k, double tolerance) {
  SignedPermutation out;
  std::array<bool, 3> used = {false, false, false};
  for (int r = 0; r < 3; ++r) {
    int found = -1;
    for (int c = 0; c < 3; ++c) {
      const double v = std::abs(k(r, c));
      if (v > 1.0 - tolerance) {
        found = c;
      } else if (v > tolerance) {
        return std::nullopt;
      }
    }
    if (found < 0 || used[found]) return std::nullopt;
    used[found] = true;
    out.column[r] = found;
    out.sign[r] = k(r, found) > 0 ? 1.0 : -1.0;
  }
  return out;
}

// Where axis `a` of the source frame goes under `k`: the target axis and the sign.
std::pair<int, double> MapAxis(const SignedPermutation& k, int a) {
  for (int r = 0; r < 3; ++r) {
    if (k.column[r] == a) return {r, k.sign[r]};
  }
  return {a, 1.0};  // unreachable for a permutation
}

std::string MatrixText(const Eigen::Matrix3d& m) {
  std::string out = "[";
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      out += StrCat(std::round(m(r, c) * 1000.0) / 1000.0, c < 2 ? " " : "");
    }
    out += r < 2 ? "; " : "]";
  }
  return out;
}

}  // namespace

std::vector<std::string> MirrorNameCandidates(std::string_view name) {
  std::vector<std::string> out;
  for (const auto& [from, to] : kSideWords) {
    const size_t at = name.find(from);
    if (at == std::string_view::npos) continue;
    std::string swapped(name);
    swapped.replace(at, from.size(), to);
    out.push_back(std::move(swapped));
  }
  for (const auto& [from, to] : kSideSuffixes) {
    if (name.size() > from.size() && name.ends_with(from)) {
      std::string swapped(name.substr(0, name.size() - from.size()));
      swapped += to;
      out.push_back(std::move(swapped));
    }
  }
  for (const auto& [from, to] : kSidePrefixes) {
    if (name.size() > 1 && name.front() == from) {
      std::string swapped(name);
      swapped.front() = to;
      out.push_back(std::move(swapped));
    }
  }
  return out;
}

absl::StatusOr<PoseMirror> PoseMirror::Create(const Skeleton& skeleton, double tolerance) {
  const int joints = skeleton.num_joints();
  PoseMirror out;
  out.partner_.resize(joints);
  for (int j = 0; j < joints; ++j) {
    out.partner_[j] = j;
    for (const std::string& candidate : MirrorNameCandidates(skeleton.joint_name(j))) {
      if (const std::optional<int> p = skeleton.FindJoint(candidate); p && *p != j) {
        out.partner_[j] = *p;
        break;
      }
    }
  }
  for (int j = 0; j < joints; ++j) {
    const int p = out.partner_[j];
    if (out.partner_[p] != j) {
      return absl::InvalidArgumentError(StrCat("mirror: joint '", skeleton.joint_name(j),
                                               "' pairs with '", skeleton.joint_name(p), "', but '",
                                               skeleton.joint_name(p), "' pairs with '",
                                               skeleton.joint_name(out.partner_[p]), "'"));
    }
    if (p > j) ++out.num_pairs_;
    const int parent = skeleton.parent(j);
    const int expected_parent = parent < 0 ? -1 : out.partner_[parent];
    if (skeleton.parent(p) != expected_parent) {
      return absl::InvalidArgumentError(StrCat(
          "mirror: joint '", skeleton.joint_name(j), "' hangs from '",
          parent < 0 ? std::string("(none)") : skeleton.joint_name(parent), "' but its partner '",
          skeleton.joint_name(p), "' from '",
          skeleton.parent(p) < 0 ? std::string("(none)") : skeleton.joint_name(skeleton.parent(p)),
          "'; a mirror image must hang from the partner of the parent"));
    }
  }
  if (out.num_pairs_ == 0) {
    return absl::InvalidArgumentError(
        StrCat("mirror: skeleton '", skeleton.name(),
               "' has no left/right joint pairs (names like lfemur/rfemur, LeftArm/RightArm, "
               "Hand_L/Hand_R)"));
  }

  // The mirror plane: its normal is the dominant axis from the right joints to the left ones.
  GlobalPose rest(skeleton);
  ForwardKinematics(skeleton, skeleton.RestPose(), &rest);
  Eigen::Vector3d across = Eigen::Vector3d::Zero();
  for (int j = 0; j < joints; ++j) {
    const int p = out.partner_[j];
    if (p <= j) continue;
    Eigen::Vector3d d = rest.joints[j].translation_m - rest.joints[p].translation_m;
    if (d.dot(across) < 0) d = -d;
    across += d;
  }
  if (across.norm() < 1e-6) {
    return absl::InvalidArgumentError(
        StrCat("mirror: cannot find the mirror plane of skeleton '", skeleton.name(),
               "': every left joint sits where its right partner does at rest"));
  }
  int lateral = 0;
  across.cwiseAbs().maxCoeff(&lateral);
  out.lateral_axis_ = static_cast<Axis>(lateral);
  Eigen::Matrix3d reflection = Eigen::Matrix3d::Identity();
  reflection(lateral, lateral) = -1.0;

  // K_j = C_j'⁻¹·M·C_j per joint; the world frame (parent of the root) maps by M itself.
  std::vector<SignedPermutation> k(joints);
  for (int j = 0; j < joints; ++j) {
    const int p = out.partner_[j];
    const Eigen::Matrix3d kj = rest.joints[p].rotation.toRotationMatrix().transpose() * reflection *
                               rest.joints[j].rotation.toRotationMatrix();
    const std::optional<SignedPermutation> permutation = AsSignedPermutation(kj, tolerance);
    if (!permutation) {
      return absl::InvalidArgumentError(
          StrCat("mirror: the rest axes of joint '", skeleton.joint_name(j),
                 "' are not the mirror image of '", skeleton.joint_name(p),
                 "''s (C_partner⁻¹·M·C = ", MatrixText(kj), ", expected a signed permutation)"));
    }
    k[j] = *permutation;
  }
  const SignedPermutation world{{0, 1, 2}, {1.0, 1.0, 1.0}};
  SignedPermutation world_reflection = world;
  world_reflection.sign[lateral] = -1.0;

  const int dofs = skeleton.num_dofs();
  out.target_.assign(dofs, -1);
  out.sign_.assign(dofs, 1.0);
  for (int j = 0; j < joints; ++j) {
    const int p = out.partner_[j];
    const RawJoint& joint = skeleton.joint(j);
    const RawJoint& mate = skeleton.joint(p);
    auto mismatch = [&](std::string_view what) {
      return absl::InvalidArgumentError(
          StrCat("mirror: joint '", joint.name, "' and its partner '", mate.name, "' ", what));
    };
    // Rotations: the k-th DOF slot of j (in Euler product order) maps onto the k-th of j'.
    const std::array<Axis, 3> axes = EulerAxes(joint.rotation_order);
    const std::array<Axis, 3> mate_axes = EulerAxes(mate.rotation_order);
    const std::array<int, 3>& slots = skeleton.rotation_dofs(j);
    const std::array<int, 3>& mate_slots = skeleton.rotation_dofs(p);
    int mate_slot = 0;
    for (int slot = 0; slot < 3; ++slot) {
      if (slots[slot] < 0) continue;
      while (mate_slot < 3 && mate_slots[mate_slot] < 0) ++mate_slot;
      if (mate_slot == 3) return mismatch("have different numbers of rotation DOFs");
      const auto [axis, sign] = MapAxis(k[j], static_cast<int>(axes[slot]));
      if (axis != static_cast<int>(mate_axes[mate_slot])) {
        return mismatch(StrCat("rotate in different orders: '", joint.name, "' ",
                               EulerOrderName(joint.rotation_order), " mirrors to axis ",
                               "XYZ"[axis], " where '", mate.name, "' has ",
                               EulerOrderName(mate.rotation_order)));
      }
      // K·R_a(θ)·K⁻¹ = R_{K a}(det K · θ), det K = −1.
      out.target_[slots[slot]] = mate_slots[mate_slot];
      out.sign_[slots[slot]] = -sign;
      ++mate_slot;
    }
    while (mate_slot < 3 && mate_slots[mate_slot] < 0) ++mate_slot;
    if (mate_slot != 3) return mismatch("have different numbers of rotation DOFs");
    // Translations live in the parent's frame: t' = K_parent·t.
    const int parent = skeleton.parent(j);
    const SignedPermutation& kp = parent < 0 ? world_reflection : k[parent];
    const std::array<int, 3>& moves = skeleton.translation_dofs(j);
    const std::array<int, 3>& mate_moves = skeleton.translation_dofs(p);
    for (int a = 0; a < 3; ++a) {
      if (moves[a] < 0) continue;
      const auto [axis, sign] = MapAxis(kp, a);
      if (mate_moves[axis] < 0) {
        return mismatch(StrCat("translate differently: '", joint.name, "' moves along ", "XYZ"[a],
                               ", which mirrors to ", "XYZ"[axis], ", a DOF '", mate.name,
                               "' lacks"));
      }
      out.target_[moves[a]] = mate_moves[axis];
      out.sign_[moves[a]] = sign;
    }
  }
  for (int d = 0; d < dofs; ++d) {
    if (out.target_[d] < 0 || out.target_[out.target_[d]] != d) {
      return absl::InvalidArgumentError(
          StrCat("mirror: DOF '", skeleton.dof_names()[d], "' has no mirror image"));
    }
  }
  return out;
}

void PoseMirror::Apply(std::span<const double> pose, std::span<double> mirrored) const {
  for (size_t d = 0; d < target_.size(); ++d) mirrored[target_[d]] = sign_[d] * pose[d];
}

void PoseMirror::Apply(std::span<const float> pose, std::span<float> mirrored) const {
  for (size_t d = 0; d < target_.size(); ++d) {
    mirrored[target_[d]] = static_cast<float>(sign_[d]) * pose[d];
  }
}

absl::StatusOr<Motion> MirrorMotion(const Motion& motion) {
  absl::StatusOr<PoseMirror> mirror = PoseMirror::Create(motion.skeleton);
  if (!mirror.ok()) {
    return absl::Status(mirror.status().code(),
                        StrCat("motion '", motion.name, "': ", mirror.status().message()));
  }
  Motion out{motion.name + "_mirror", motion.skeleton, motion.fps,
             std::vector<double>(motion.poses.size())};
  for (int f = 0; f < motion.num_frames(); ++f)
    mirror->Apply(motion.frame(f), out.mutable_frame(f));
  return out;
}

}  // namespace posecast
