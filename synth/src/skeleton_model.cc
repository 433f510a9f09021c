#include "posecast/synth/skeleton_model.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "posecast/core/asf.h"
#include "posecast/core/file_io.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

constexpr char kModelFormat[] = "posecast-skeleton-model";
// Version 2 added the bone-direction statistics; version-1 files still load (without them).
constexpr int kModelVersion = 2;
constexpr int kOldestModelVersion = 1;

absl::Status CheckAsf(const Skeleton& skeleton) {
  for (int j = 1; j < skeleton.num_joints(); ++j) {
    if (!skeleton.joint(j).asf.has_value()) {
      return absl::InvalidArgumentError(StrCat("skeleton '", skeleton.name(), "': joint '",
                                               skeleton.joint_name(j),
                                               "' has no ASF bone data (bone lengths need an "
                                               "ASF-derived skeleton)"));
    }
  }
  return absl::OkStatus();
}

Eigen::Quaterniond AxisRotationOf(const AsfBone& bone) {
  return EulerToQuaternion(bone.axis_order, bone.axis_rad).normalized();
}

// Recomputes every offset that hangs off a bone from the bone's ASF direction and length, with
// the same expression as the ASF reader so that unchanged bones reproduce it bit for bit.
absl::StatusOr<Skeleton> Rebuild(RawSkeleton raw) {
  const int n = static_cast<int>(raw.joints.size());
  for (int j = 1; j < n; ++j) {
    RawJoint& joint = raw.joints[j];
    const int p = joint.parent;
    if (p <= 0) continue;  // children of the root keep the root-relative offset
    const AsfBone& bone = *raw.joints[p].asf;
    joint.offset_m = AxisRotationOf(bone).conjugate() * (bone.direction * bone.length_m);
  }
  for (RawEndSite& end : raw.end_sites) {
    if (end.parent <= 0 || end.parent >= n) continue;
    const AsfBone& bone = *raw.joints[end.parent].asf;
    end.offset_m = AxisRotationOf(bone).conjugate() * (bone.direction * bone.length_m);
  }
  return BuildSkeleton(std::move(raw));
}

// "lfemur" ↔ "rfemur".
std::string MirrorName(const std::string& name) {
  if (name.size() < 2) return {};
  if (name[0] == 'l') return "r" + name.substr(1);
  if (name[0] == 'r') return "l" + name.substr(1);
  return {};
}

}  // namespace

absl::StatusOr<std::vector<std::string>> BoneNames(const Skeleton& skeleton) {
  if (absl::Status s = CheckAsf(skeleton); !s.ok()) return s;
  std::vector<std::string> names;
  for (int j = 1; j < skeleton.num_joints(); ++j) names.push_back(skeleton.joint_name(j));
  return names;
}

absl::StatusOr<std::vector<double>> BoneLengths(const Skeleton& skeleton) {
  if (absl::Status s = CheckAsf(skeleton); !s.ok()) return s;
  std::vector<double> lengths;
  for (int j = 1; j < skeleton.num_joints(); ++j)
    lengths.push_back(skeleton.joint(j).asf->length_m);
  return lengths;
}

absl::StatusOr<Skeleton> WithBoneLengths(const Skeleton& skeleton,
                                         std::span<const double> lengths_m) {
  if (absl::Status s = CheckAsf(skeleton); !s.ok()) return s;
  const int num_bones = skeleton.num_joints() - 1;
  if (static_cast<int>(lengths_m.size()) != num_bones) {
    return absl::InvalidArgumentError(StrCat("skeleton '", skeleton.name(), "' has ", num_bones,
                                             " bones, got ", lengths_m.size(), " lengths"));
  }
  RawSkeleton raw = skeleton.raw();
  for (int j = 1; j < skeleton.num_joints(); ++j) {
    for (const RawDof& dof : raw.joints[j].dofs) {
      if (!IsRotation(dof.type)) {
        return absl::InvalidArgumentError(
            StrCat("bone '", raw.joints[j].name,
                   "' has a translation DOF; bone lengths cannot be changed under it"));
      }
    }
    const double l = lengths_m[j - 1];
    if (!std::isfinite(l) || !(l > 0.0)) {
      return absl::InvalidArgumentError(
          StrCat("bone '", raw.joints[j].name, "': expected a positive finite length, got ", l));
    }
    raw.joints[j].asf->length_m = l;
  }
  return Rebuild(std::move(raw));
}

absl::StatusOr<std::vector<Eigen::Vector3d>> BoneDirections(const Skeleton& skeleton) {
  if (absl::Status s = CheckAsf(skeleton); !s.ok()) return s;
  std::vector<Eigen::Vector3d> directions;
  for (int j = 1; j < skeleton.num_joints(); ++j) {
    directions.push_back(skeleton.joint(j).asf->direction);
  }
  return directions;
}

absl::StatusOr<Skeleton> WithBoneGeometry(const Skeleton& skeleton,
                                          std::span<const double> lengths_m,
                                          std::span<const Eigen::Vector3d> directions) {
  absl::StatusOr<Skeleton> lengthened = WithBoneLengths(skeleton, lengths_m);
  if (!lengthened.ok()) return lengthened.status();
  if (directions.size() != lengths_m.size()) {
    return absl::InvalidArgumentError(StrCat("skeleton '", skeleton.name(), "' has ",
                                             lengths_m.size(), " bones, got ", directions.size(),
                                             " directions"));
  }
  RawSkeleton raw = lengthened->raw();
  for (int j = 1; j < lengthened->num_joints(); ++j) {
    const Eigen::Vector3d& d = directions[j - 1];
    if (!d.allFinite() || !(d.norm() > 1e-9)) {
      return absl::InvalidArgumentError(
          StrCat("bone '", raw.joints[j].name, "': expected a non-zero finite direction"));
    }
    raw.joints[j].asf->direction = d.normalized();
  }
  return Rebuild(std::move(raw));
}

Eigen::Matrix<double, 3, 2> BoneDirectionBasis(const Eigen::Vector3d& direction) {
  const Eigen::Vector3d d = direction.normalized();
  const Eigen::Vector3d ref =
      std::abs(d.y()) > 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d e1 = ref.cross(d).normalized();
  Eigen::Matrix<double, 3, 2> basis;
  basis.col(0) = e1;
  basis.col(1) = d.cross(e1);
  return basis;
}

Eigen::Vector3d CorrectedBoneDirection(const Eigen::Vector3d& mean, const Eigen::Vector2d& w) {
  return (mean + BoneDirectionBasis(mean) * w).normalized();
}

Eigen::Vector2d BoneDirectionCoordinates(const Eigen::Vector3d& mean,
                                         const Eigen::Vector3d& direction) {
  const Eigen::Vector3d d = direction.normalized();
  const double along = mean.normalized().dot(d);
  // Beyond 90° the gnomonic chart does not reach; such a bone is not a correction of the mean.
  const double safe = std::max(along, 1e-3);
  return BoneDirectionBasis(mean).transpose() * d / safe;
}

absl::StatusOr<SkeletonModel> SkeletonModel::Learn(std::span<const Skeleton> subjects,
                                                   const SkeletonModelOptions& options) {
  if (subjects.size() < 2) {
    return absl::InvalidArgumentError(
        StrCat("a skeleton model needs at least two subjects, got ", subjects.size()));
  }
  if (!(options.explained_variance > 0.0 && options.explained_variance <= 1.0) ||
      options.max_components < 0 || !(options.min_residual_sd > 0.0) ||
      !(options.min_asymmetry_sd > 0.0)) {
    return absl::InvalidArgumentError(
        "skeleton model options: expected explained_variance in (0, 1], max_components >= 0 and "
        "positive σ floors");
  }
  const Skeleton& first = subjects[0];
  absl::StatusOr<std::vector<std::string>> names = BoneNames(first);
  if (!names.ok()) return names.status();
  const int num_bones = static_cast<int>(names->size());
  if (num_bones == 0) return absl::InvalidArgumentError("the first subject has no bones");
  const int num_subjects = static_cast<int>(subjects.size());
  Eigen::MatrixXd lengths(num_subjects, num_bones);
  std::vector<Eigen::Vector3d> direction_sum(num_bones, Eigen::Vector3d::Zero());
  for (int i = 0; i < num_subjects; ++i) {
    std::string difference;
    if (!subjects[i].SameTopology(first, &difference)) {
      return absl::InvalidArgumentError(StrCat("subject ", i, " ('", subjects[i].name(),
                                               "') differs from subject 0: ", difference));
    }
    absl::StatusOr<std::vector<double>> l = BoneLengths(subjects[i]);
    if (!l.ok()) return l.status();
    for (int b = 0; b < num_bones; ++b) {
      lengths(i, b) = (*l)[b];
      direction_sum[b] += subjects[i].joint(b + 1).asf->direction;
    }
  }

  SkeletonModel model;
  model.num_subjects_ = num_subjects;
  model.bone_names_ = *names;
  const Eigen::VectorXd mean = lengths.colwise().mean().transpose();
  RawSkeleton raw = first.raw();
  for (int b = 0; b < num_bones; ++b) {
    AsfBone& bone = *raw.joints[b + 1].asf;
    bone.length_m = mean[b];
    if (direction_sum[b].norm() > 1e-9) bone.direction = direction_sum[b].normalized();
  }
  raw.name = "mean";
  absl::StatusOr<Skeleton> mean_skeleton = Rebuild(std::move(raw));
  if (!mean_skeleton.ok()) return mean_skeleton.status();
  model.template_ = *std::move(mean_skeleton);
  model.mean_.assign(mean.data(), mean.data() + num_bones);
  if (absl::Status s = model.Finish(); !s.ok()) return s;

  // Relative lengths, tied into groups.
  const int num_groups = model.num_groups();
  Eigen::MatrixXd groups = Eigen::MatrixXd::Zero(num_subjects, num_groups);
  Eigen::MatrixXd asym = Eigen::MatrixXd::Zero(num_subjects, num_groups);
  std::vector<int> count(num_groups, 0);
  for (int b = 0; b < num_bones; ++b) ++count[model.group_of_[b]];
  for (int i = 0; i < num_subjects; ++i) {
    for (int b = 0; b < num_bones; ++b) {
      const int g = model.group_of_[b];
      const double x = lengths(i, b) / mean[b];
      groups(i, g) += x / count[g];
      if (count[g] == 2) asym(i, g) += model.bone_names_[b][0] == 'l' ? x : -x;
    }
  }
  model.asymmetry_sd_ = Eigen::VectorXd::Zero(num_groups);
  for (int g = 0; g < num_groups; ++g) {
    if (count[g] != 2) continue;
    const double sd = std::sqrt(asym.col(g).squaredNorm() / num_subjects);
    model.asymmetry_sd_[g] = std::max(sd, options.min_asymmetry_sd);
  }
  // Direction statistics on the template's mean directions and bases (see the header).
  if (!(options.min_direction_sd_rad > 0.0) || !(options.min_direction_asymmetry_sd_rad > 0.0)) {
    return absl::InvalidArgumentError("skeleton model options: expected positive direction floors");
  }
  {
    const std::vector<Eigen::Vector3d> mean_dirs = *BoneDirections(model.template_);
    Eigen::MatrixX2d sum_sq = Eigen::MatrixX2d::Zero(num_groups, 2);
    Eigen::MatrixX2d asym_sq = Eigen::MatrixX2d::Zero(num_groups, 2);
    const Eigen::Array2d mirror(-1.0, 1.0);
    for (int i = 0; i < num_subjects; ++i) {
      Eigen::MatrixX2d avg = Eigen::MatrixX2d::Zero(num_groups, 2);
      Eigen::MatrixX2d diff = Eigen::MatrixX2d::Zero(num_groups, 2);
      for (int b = 0; b < num_bones; ++b) {
        const int g = model.group_of_[b];
        const Eigen::Vector2d w =
            BoneDirectionCoordinates(mean_dirs[b], subjects[i].joint(b + 1).asf->direction);
        if (count[g] != 2) {
          avg.row(g) = w.transpose();
        } else if (model.bone_names_[b][0] == 'l') {
          avg.row(g) += 0.5 * w.transpose();
          diff.row(g) += w.transpose();
        } else {
          avg.row(g) += 0.5 * (mirror * w.array()).matrix().transpose();
          diff.row(g) -= (mirror * w.array()).matrix().transpose();
        }
      }
      sum_sq += avg.cwiseAbs2();
      asym_sq += diff.cwiseAbs2();
    }
    model.direction_sd_ =
        (sum_sq / num_subjects).cwiseSqrt().cwiseMax(options.min_direction_sd_rad);
    model.direction_asymmetry_sd_ =
        (asym_sq / num_subjects).cwiseSqrt().cwiseMax(options.min_direction_asymmetry_sd_rad);
    for (int g = 0; g < num_groups; ++g) {
      if (count[g] != 2) model.direction_asymmetry_sd_.row(g).setZero();
    }
  }
  const Eigen::MatrixXd centred = groups.rowwise() - groups.colwise().mean();
  const Eigen::MatrixXd covariance = centred.transpose() * centred / (num_subjects - 1);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(covariance);
  // Descending order.
  const Eigen::VectorXd values = eig.eigenvalues().reverse().cwiseMax(0.0);
  const Eigen::MatrixXd vectors = eig.eigenvectors().rowwise().reverse();
  const double total = values.sum();
  int h = 0;
  double explained = 0.0;
  while (h < options.max_components && h < num_groups && h < num_subjects - 1 &&
         (total <= 0.0 || explained < options.explained_variance * total)) {
    explained += values[h];
    ++h;
  }
  double residual_variance = 0.0;
  if (num_groups > h) residual_variance = values.tail(num_groups - h).sum() / (num_groups - h);
  model.residual_sd_ = std::max(std::sqrt(residual_variance), options.min_residual_sd);
  model.components_ = vectors.leftCols(h).transpose();
  model.component_sd_ = values.head(h).cwiseSqrt().cwiseMax(model.residual_sd_);
  if (absl::Status s = model.Finish(); !s.ok()) return s;
  return model;
}

absl::Status SkeletonModel::Finish() {
  const int num_bones = static_cast<int>(bone_names_.size());
  std::map<std::string, int> index;
  for (int b = 0; b < num_bones; ++b) index[bone_names_[b]] = b;
  group_of_.assign(num_bones, -1);
  group_names_.clear();
  for (int b = 0; b < num_bones; ++b) {
    if (group_of_[b] >= 0) continue;
    const int g = static_cast<int>(group_names_.size());
    group_of_[b] = g;
    auto it = index.find(MirrorName(bone_names_[b]));
    if (it != index.end() && group_of_[it->second] < 0) {
      group_of_[it->second] = g;
      group_names_.push_back(bone_names_[b].substr(1));
    } else {
      group_names_.push_back(bone_names_[b]);
    }
  }
  const int num_groups = static_cast<int>(group_names_.size());
  if (components_.size() == 0) components_.resize(0, num_groups);
  if (asymmetry_sd_.size() == 0) asymmetry_sd_ = Eigen::VectorXd::Zero(num_groups);
  if (components_.cols() != num_groups || component_sd_.size() != components_.rows() ||
      asymmetry_sd_.size() != num_groups) {
    return absl::InvalidArgumentError(
        StrCat("skeleton model: expected ", num_groups, " groups in components and asymmetry_sd"));
  }
  // Group averages g = G·s with G(g, b) = 1 / (mean_b · count_g); asymmetry a = D·s.
  std::vector<int> count(num_groups, 0);
  for (int b = 0; b < num_bones; ++b) ++count[group_of_[b]];
  Eigen::MatrixXd g_matrix = Eigen::MatrixXd::Zero(num_groups, num_bones);
  Eigen::MatrixXd d_matrix = Eigen::MatrixXd::Zero(num_groups, num_bones);
  for (int b = 0; b < num_bones; ++b) {
    const int g = group_of_[b];
    g_matrix(g, b) = 1.0 / (mean_[b] * count[g]);
    if (count[g] == 2) d_matrix(g, b) = (bone_names_[b][0] == 'l' ? 1.0 : -1.0) / mean_[b];
  }
  // Whitening of the PPCA covariance V Λ Vᵀ + σ²(I − V Vᵀ): [Λ^-½ Vᵀ ; σ⁻¹ (I − V Vᵀ)].
  const int h = static_cast<int>(components_.rows());
  int num_pairs = 0;
  for (int g = 0; g < num_groups; ++g) num_pairs += count[g] == 2 ? 1 : 0;
  const int rows = h + num_groups + num_pairs;
  prior_a_ = Eigen::MatrixXd::Zero(rows, num_bones);
  prior_b_ = Eigen::VectorXd::Zero(rows);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(num_groups);
  for (int k = 0; k < h; ++k) {
    prior_a_.row(k) = components_.row(k) * g_matrix / component_sd_[k];
    prior_b_[k] = -components_.row(k).dot(ones) / component_sd_[k];
  }
  const Eigen::MatrixXd outside =
      Eigen::MatrixXd::Identity(num_groups, num_groups) - components_.transpose() * components_;
  prior_a_.middleRows(h, num_groups) = outside * g_matrix / residual_sd_;
  prior_b_.segment(h, num_groups) = -outside * ones / residual_sd_;
  int row = h + num_groups;
  for (int g = 0; g < num_groups; ++g) {
    if (count[g] != 2) continue;
    prior_a_.row(row++) = d_matrix.row(g) / asymmetry_sd_[g];
  }
  // Direction prior over w (2 per bone): unpaired w/σ; pairs (w_l + S w_r)/2/σ and
  // (w_l − S w_r)/σ_asym, S = diag(−1, 1).
  direction_prior_a_.resize(0, 2 * num_bones);
  if (direction_sd_.rows() == 0) return absl::OkStatus();
  if (direction_sd_.rows() != num_groups || direction_asymmetry_sd_.rows() != num_groups) {
    return absl::InvalidArgumentError(StrCat("skeleton model: expected ", num_groups,
                                             " groups in direction_sd and direction_asymmetry_sd"));
  }
  if (!(direction_sd_.array() > 0.0).all() || !direction_sd_.allFinite() ||
      !direction_asymmetry_sd_.allFinite()) {
    return absl::InvalidArgumentError("skeleton model: expected positive finite direction_sd");
  }
  direction_prior_a_ = Eigen::MatrixXd::Zero(2 * (num_groups + num_pairs), 2 * num_bones);
  std::vector<int> first(num_groups, -1), second(num_groups, -1);
  for (int b = 0; b < num_bones; ++b) {
    const int g = group_of_[b];
    (first[g] < 0 ? first[g] : second[g]) = b;
  }
  row = 0;
  for (int g = 0; g < num_groups; ++g) {
    for (int k = 0; k < 2; ++k) {
      if (count[g] != 2) {
        direction_prior_a_(row++, 2 * first[g] + k) = 1.0 / direction_sd_(g, k);
        continue;
      }
      const int l = bone_names_[first[g]][0] == 'l' ? first[g] : second[g];
      const int r = l == first[g] ? second[g] : first[g];
      const double sign = k == 0 ? -1.0 : 1.0;
      if (!(direction_asymmetry_sd_(g, k) > 0.0)) {
        return absl::InvalidArgumentError(
            StrCat("skeleton model: expected a positive direction_asymmetry_sd for group '",
                   group_names_[g], "'"));
      }
      direction_prior_a_(row, 2 * l + k) = 0.5 / direction_sd_(g, k);
      direction_prior_a_(row++, 2 * r + k) = 0.5 * sign / direction_sd_(g, k);
      direction_prior_a_(row, 2 * l + k) = 1.0 / direction_asymmetry_sd_(g, k);
      direction_prior_a_(row++, 2 * r + k) = -sign / direction_asymmetry_sd_(g, k);
    }
  }
  return absl::OkStatus();
}

Eigen::VectorXd SkeletonModel::Coefficients(std::span<const double> lengths_m) const {
  const int num_groups = this->num_groups();
  Eigen::VectorXd g = Eigen::VectorXd::Zero(num_groups);
  std::vector<int> count(num_groups, 0);
  for (int b = 0; b < num_bones(); ++b) ++count[group_of_[b]];
  for (int b = 0; b < num_bones() && b < static_cast<int>(lengths_m.size()); ++b) {
    g[group_of_[b]] += lengths_m[b] / mean_[b] / count[group_of_[b]];
  }
  return components_ * (g - Eigen::VectorXd::Ones(num_groups));
}

std::string SkeletonModel::Serialize() const {
  nlohmann::ordered_json j;
  j["format"] = kModelFormat;
  // Without direction statistics the model is exactly a version-1 one (as loaded from one).
  j["version"] = has_direction_prior() ? kModelVersion : kOldestModelVersion;
  j["subjects"] = num_subjects_;
  j["bones"] = bone_names_;
  j["mean_length_m"] = mean_;
  std::vector<std::vector<double>> components(components_.rows());
  for (int k = 0; k < components_.rows(); ++k) {
    components[k].assign(components_.cols(), 0.0);
    for (int g = 0; g < components_.cols(); ++g) components[k][g] = components_(k, g);
  }
  j["groups"] = group_names_;
  j["components"] = components;
  j["component_sd"] =
      std::vector<double>(component_sd_.data(), component_sd_.data() + component_sd_.size());
  j["residual_sd"] = residual_sd_;
  j["asymmetry_sd"] =
      std::vector<double>(asymmetry_sd_.data(), asymmetry_sd_.data() + asymmetry_sd_.size());
  auto rows = [](const Eigen::MatrixX2d& m) {
    std::vector<std::array<double, 2>> out(m.rows());
    for (int g = 0; g < m.rows(); ++g) out[g] = {m(g, 0), m(g, 1)};
    return out;
  };
  if (has_direction_prior()) {
    j["direction_sd_rad"] = rows(direction_sd_);
    j["direction_asymmetry_sd_rad"] = rows(direction_asymmetry_sd_);
  }
  absl::StatusOr<std::string> asf = WriteAsf(template_);
  j["template_asf"] = asf.ok() ? *asf : std::string();
  return j.dump(1) + "\n";
}

absl::StatusOr<SkeletonModel> SkeletonModel::Parse(std::string_view text, std::string_view source) {
  auto error = [&](std::string_view what) {
    return absl::InvalidArgumentError(StrCat(source, ": ", what));
  };
  nlohmann::json j = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return error("expected a JSON object");
  if (!j.contains("format") || j["format"] != kModelFormat) {
    return error(StrCat("expected \"format\": \"", kModelFormat, "\""));
  }
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<int>() < kOldestModelVersion || j["version"].get<int>() > kModelVersion) {
    return error(StrCat("expected \"version\" ", kOldestModelVersion, " to ", kModelVersion,
                        " (this build reads up to ", kModelVersion, ")"));
  }
  const int version = j["version"].get<int>();
  SkeletonModel model;
  try {
    const std::string asf_text = j.at("template_asf").get<std::string>();
    absl::StatusOr<Skeleton> skeleton = ParseAsf(asf_text, StrCat(source, ":template_asf"));
    if (!skeleton.ok()) return skeleton.status();
    model.template_ = *std::move(skeleton);
    model.num_subjects_ = j.at("subjects").get<int>();
    model.bone_names_ = j.at("bones").get<std::vector<std::string>>();
    absl::StatusOr<std::vector<std::string>> names = BoneNames(model.template_);
    if (!names.ok()) return error(std::string(names.status().message()));
    if (*names != model.bone_names_) {
      return error("expected \"bones\" to list the template skeleton's bones in joint order");
    }
    model.mean_ = *BoneLengths(model.template_);
    const auto components = j.at("components").get<std::vector<std::vector<double>>>();
    const auto component_sd = j.at("component_sd").get<std::vector<double>>();
    const auto asymmetry_sd = j.at("asymmetry_sd").get<std::vector<double>>();
    model.residual_sd_ = j.at("residual_sd").get<double>();
    if (!(model.residual_sd_ > 0.0) || !std::isfinite(model.residual_sd_)) {
      return error("expected a positive \"residual_sd\"");
    }
    const size_t num_groups = asymmetry_sd.size();
    model.components_.resize(static_cast<int>(components.size()), static_cast<int>(num_groups));
    for (size_t k = 0; k < components.size(); ++k) {
      if (components[k].size() != num_groups) {
        return error(StrCat("expected component ", k, " to have ", num_groups, " values"));
      }
      for (size_t g = 0; g < num_groups; ++g) {
        if (!std::isfinite(components[k][g])) return error("expected finite components");
        model.components_(k, g) = components[k][g];
      }
    }
    if (component_sd.size() != components.size()) {
      return error("expected one \"component_sd\" per component");
    }
    model.component_sd_ = Eigen::Map<const Eigen::VectorXd>(component_sd.data(),
                                                            static_cast<int>(component_sd.size()));
    model.asymmetry_sd_ =
        Eigen::Map<const Eigen::VectorXd>(asymmetry_sd.data(), static_cast<int>(num_groups));
    for (double sd : component_sd) {
      if (!(sd > 0.0) || !std::isfinite(sd)) return error("expected positive \"component_sd\"");
    }
    if (version >= 2) {
      auto read_rows = [&](const char* key, Eigen::MatrixX2d* m) -> absl::Status {
        const auto v = j.at(key).get<std::vector<std::array<double, 2>>>();
        if (v.size() != num_groups) {
          return error(StrCat("expected \"", key, "\" to have ", num_groups, " rows"));
        }
        m->resize(static_cast<int>(num_groups), 2);
        for (size_t g = 0; g < num_groups; ++g) {
          if (!std::isfinite(v[g][0]) || !std::isfinite(v[g][1]) || v[g][0] < 0.0 ||
              v[g][1] < 0.0) {
            return error(StrCat("expected finite, non-negative \"", key, "\" (row ", g, ")"));
          }
          m->row(g) << v[g][0], v[g][1];
        }
        return absl::OkStatus();
      };
      if (absl::Status s = read_rows("direction_sd_rad", &model.direction_sd_); !s.ok()) return s;
      if (absl::Status s = read_rows("direction_asymmetry_sd_rad", &model.direction_asymmetry_sd_);
          !s.ok()) {
        return s;
      }
    }
  } catch (const nlohmann::json::exception& e) {
    return error(StrCat("malformed skeleton model: ", e.what()));
  }
  // Unpaired groups carry σ 0; pairs need a positive one.
  if (absl::Status s = model.Finish(); !s.ok()) return error(std::string(s.message()));
  std::vector<int> count(model.num_groups(), 0);
  for (int g : model.group_of_) ++count[g];
  for (int g = 0; g < model.num_groups(); ++g) {
    if (count[g] == 2 && !(model.asymmetry_sd_[g] > 0.0)) {
      return error(
          StrCat("expected a positive asymmetry_sd for group '", model.group_names_[g], "'"));
    }
  }
  if (!model.prior_a_.allFinite()) return error("expected a finite prior");
  return model;
}

absl::Status SkeletonModel::Save(const std::string& path) const {
  return WriteFileBytes(path, Serialize());
}

absl::StatusOr<SkeletonModel> SkeletonModel::Load(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  return Parse(*bytes, path);
}

}  // namespace posecast::synth
