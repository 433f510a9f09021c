#include "posecast/core/skeleton.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <unordered_set>

#include "posecast/core/str_cat.h"

namespace posecast {
namespace {

constexpr std::array<std::string_view, 6> kDofNames = {"tx", "ty", "tz", "rx", "ry", "rz"};

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }

absl::Status JointError(const RawSkeleton& raw, int j, std::string_view what) {
  const std::string& name = raw.joints[j].name;
  return absl::InvalidArgumentError(StrCat("skeleton '", raw.name, "': joint ", j,
                                           name.empty() ? std::string() : StrCat(" '", name, "'"),
                                           ": ", what));
}

absl::Status ValidateJoint(const RawSkeleton& raw, int j) {
  const RawJoint& joint = raw.joints[j];
  const int n = static_cast<int>(raw.joints.size());
  if (joint.name.empty()) return JointError(raw, j, "has an empty name");
  if (joint.parent < -1 || joint.parent >= n || joint.parent == j) {
    return JointError(raw, j, StrCat("parent index ", joint.parent, " is out of range"));
  }
  if (!Finite(joint.offset_m)) return JointError(raw, j, "offset is not finite");
  if (!joint.pre_rotation.coeffs().allFinite() ||
      std::abs(joint.pre_rotation.squaredNorm() - 1.0) > 1e-6) {
    return JointError(raw, j, "pre_rotation is not a unit quaternion");
  }
  bool seen[6] = {false, false, false, false, false, false};
  for (const RawDof& dof : joint.dofs) {
    const int t = static_cast<int>(dof.type);
    if (t < 0 || t > 5) return JointError(raw, j, "has a DOF of unknown type");
    if (seen[t]) {
      return JointError(raw, j, StrCat("DOF ", kDofNames[t], " appears twice"));
    }
    seen[t] = true;
    if (std::isnan(dof.limit_min) || std::isnan(dof.limit_max) || dof.limit_min > dof.limit_max) {
      return JointError(raw, j, StrCat("DOF ", kDofNames[t], " has limits min > max or NaN"));
    }
  }
  if (joint.asf) {
    if (!Finite(joint.asf->direction) || !Finite(joint.asf->axis_rad) ||
        !std::isfinite(joint.asf->length_m)) {
      return JointError(raw, j, "ASF bone data is not finite");
    }
  }
  return absl::OkStatus();
}

}  // namespace

std::string_view DofTypeName(DofType type) { return kDofNames[static_cast<int>(type)]; }

std::optional<DofType> ParseDofType(std::string_view name) {
  if (name.size() != 2) return std::nullopt;
  const char a = static_cast<char>(std::tolower(static_cast<unsigned char>(name[0])));
  const char b = static_cast<char>(std::tolower(static_cast<unsigned char>(name[1])));
  for (int t = 0; t < 6; ++t) {
    if (kDofNames[t][0] == a && kDofNames[t][1] == b) return static_cast<DofType>(t);
  }
  return std::nullopt;
}

std::span<const int> Skeleton::children(int j) const {
  return std::span<const int>(children_flat_)
      .subspan(children_begin_[j], children_begin_[j + 1] - children_begin_[j]);
}

std::optional<int> Skeleton::FindJoint(std::string_view name) const {
  for (int j = 0; j < num_joints(); ++j) {
    if (raw_.joints[j].name == name) return j;
  }
  return std::nullopt;
}

std::optional<int> Skeleton::FindDof(std::string_view dof_name) const {
  for (int d = 0; d < num_dofs(); ++d) {
    if (dof_names_[d] == dof_name) return d;
  }
  return std::nullopt;
}

std::optional<int> Skeleton::FindEndSite(std::string_view name) const {
  for (int e = 0; e < num_end_sites(); ++e) {
    if (raw_.end_sites[e].name == name) return e;
  }
  return std::nullopt;
}

std::vector<double> Skeleton::RestPose() const {
  std::vector<double> pose(num_dofs(), 0.0);
  for (int d = 0; d < num_dofs(); ++d) {
    const Dof& dof = dofs_[d];
    if (!IsRotation(dof.type)) {
      pose[d] = raw_.joints[dof.joint].offset_m[static_cast<int>(DofAxis(dof.type))];
    }
  }
  return pose;
}

bool Skeleton::SameTopology(const Skeleton& other, std::string* difference) const {
  auto fail = [&](std::string message) {
    if (difference) *difference = std::move(message);
    return false;
  };
  const int n = std::min(num_joints(), other.num_joints());
  for (int j = 0; j < n; ++j) {
    const RawJoint& a = raw_.joints[j];
    const RawJoint& b = other.raw_.joints[j];
    if (a.name != b.name) {
      return fail(
          StrCat("joint ", j, " is '", a.name, "' here but '", b.name, "' in the other skeleton"));
    }
    const std::string parent_a = a.parent < 0 ? "(none)" : raw_.joints[a.parent].name;
    const std::string parent_b = b.parent < 0 ? "(none)" : other.raw_.joints[b.parent].name;
    if (parent_a != parent_b) {
      return fail(StrCat("joint '", a.name, "' has parent '", parent_a, "' here but '", parent_b,
                         "' in the other skeleton"));
    }
    std::string dofs_a;
    std::string dofs_b;
    for (const RawDof& d : a.dofs) StrAppend(&dofs_a, DofTypeName(d.type), " ");
    for (const RawDof& d : b.dofs) StrAppend(&dofs_b, DofTypeName(d.type), " ");
    if (dofs_a != dofs_b || a.rotation_order != b.rotation_order) {
      return fail(StrCat("joint '", a.name, "' has DOFs [", dofs_a, "] order ",
                         EulerOrderName(a.rotation_order), " here but [", dofs_b, "] order ",
                         EulerOrderName(b.rotation_order), " in the other skeleton"));
    }
  }
  if (num_joints() != other.num_joints()) {
    const bool more_here = num_joints() > other.num_joints();
    const std::string& extra = more_here ? raw_.joints[n].name : other.raw_.joints[n].name;
    return fail(StrCat("joint '", extra, "' exists only in ", more_here ? "this" : "the other",
                       " skeleton (", num_joints(), " vs ", other.num_joints(), " joints)"));
  }
  return true;
}

absl::StatusOr<Skeleton> BuildSkeleton(RawSkeleton raw) {
  const int n = static_cast<int>(raw.joints.size());
  if (n == 0) {
    return absl::InvalidArgumentError(StrCat("skeleton '", raw.name, "' has no joints"));
  }
  int root = -1;
  std::unordered_set<std::string> names;
  for (int j = 0; j < n; ++j) {
    if (absl::Status s = ValidateJoint(raw, j); !s.ok()) return s;
    if (!names.insert(raw.joints[j].name).second) return JointError(raw, j, "name is repeated");
    if (raw.joints[j].parent == -1) {
      if (root != -1) {
        return JointError(raw, j,
                          StrCat("is a second root (joint ", root, " '", raw.joints[root].name,
                                 "' is the first)"));
      }
      root = j;
    }
  }
  if (root == -1) {
    return absl::InvalidArgumentError(
        StrCat("skeleton '", raw.name, "' has no root (a joint with parent -1)"));
  }
  for (size_t e = 0; e < raw.end_sites.size(); ++e) {
    const RawEndSite& site = raw.end_sites[e];
    if (site.name.empty() || !names.insert(site.name).second) {
      return absl::InvalidArgumentError(StrCat("skeleton '", raw.name, "': end site ", e, " '",
                                               site.name, "' has an empty or repeated name"));
    }
    if (site.parent < 0 || site.parent >= n) {
      return absl::InvalidArgumentError(StrCat("skeleton '", raw.name, "': end site '", site.name,
                                               "' has parent index ", site.parent,
                                               " out of range"));
    }
    if (!Finite(site.offset_m)) {
      return absl::InvalidArgumentError(
          StrCat("skeleton '", raw.name, "': end site '", site.name, "' offset is not finite"));
    }
  }

  // Depth-first order, children in their raw order.
  std::vector<std::vector<int>> raw_children(n);
  for (int j = 0; j < n; ++j) {
    if (raw.joints[j].parent >= 0) raw_children[raw.joints[j].parent].push_back(j);
  }
  std::vector<int> order;
  order.reserve(n);
  std::vector<int> stack = {root};
  while (!stack.empty()) {
    const int j = stack.back();
    stack.pop_back();
    order.push_back(j);
    for (auto it = raw_children[j].rbegin(); it != raw_children[j].rend(); ++it) {
      stack.push_back(*it);
    }
    if (static_cast<int>(order.size()) > n) break;
  }
  if (static_cast<int>(order.size()) != n) {
    std::vector<bool> reached(n, false);
    for (int j : order) reached[j] = true;
    for (int j = 0; j < n; ++j) {
      if (!reached[j]) return JointError(raw, j, "is not reachable from the root (parent cycle)");
    }
  }
  std::vector<int> new_index(n);
  for (int k = 0; k < n; ++k) new_index[order[k]] = k;

  Skeleton skeleton;
  skeleton.raw_.name = std::move(raw.name);
  skeleton.raw_.units = raw.units;
  skeleton.raw_.joints.reserve(n);
  for (int k = 0; k < n; ++k) {
    RawJoint joint = std::move(raw.joints[order[k]]);
    if (joint.parent >= 0) joint.parent = new_index[joint.parent];
    joint.pre_rotation.normalize();
    skeleton.raw_.joints.push_back(std::move(joint));
  }
  skeleton.raw_.end_sites = std::move(raw.end_sites);
  for (RawEndSite& site : skeleton.raw_.end_sites) site.parent = new_index[site.parent];

  skeleton.first_dof_.resize(n);
  skeleton.translation_dofs_.assign(n, {-1, -1, -1});
  skeleton.rotation_dofs_.assign(n, {-1, -1, -1});
  skeleton.children_begin_.assign(n + 1, 0);
  for (int j = 0; j < n; ++j) {
    const RawJoint& joint = skeleton.raw_.joints[j];
    skeleton.first_dof_[j] = static_cast<int>(skeleton.dofs_.size());
    const auto axes = EulerAxes(joint.rotation_order);
    for (const RawDof& raw_dof : joint.dofs) {
      const int index = static_cast<int>(skeleton.dofs_.size());
      skeleton.dofs_.push_back({raw_dof.type, j, raw_dof.limit_min, raw_dof.limit_max});
      skeleton.dof_names_.push_back(StrCat(joint.name, ".", DofTypeName(raw_dof.type)));
      const Axis axis = DofAxis(raw_dof.type);
      if (IsRotation(raw_dof.type)) {
        for (int slot = 0; slot < 3; ++slot) {
          if (axes[slot] == axis) skeleton.rotation_dofs_[j][slot] = index;
        }
      } else {
        skeleton.translation_dofs_[j][static_cast<int>(axis)] = index;
      }
    }
  }
  for (int j = 0; j < n; ++j) {
    const int p = skeleton.raw_.joints[j].parent;
    if (p >= 0) ++skeleton.children_begin_[p + 1];
  }
  for (int j = 0; j < n; ++j) skeleton.children_begin_[j + 1] += skeleton.children_begin_[j];
  skeleton.children_flat_.resize(n > 0 ? n - 1 : 0);
  std::vector<int> fill(skeleton.children_begin_.begin(), skeleton.children_begin_.end() - 1);
  for (int j = 0; j < n; ++j) {
    const int p = skeleton.raw_.joints[j].parent;
    if (p >= 0) skeleton.children_flat_[fill[p]++] = j;
  }
  return skeleton;
}

}  // namespace posecast
