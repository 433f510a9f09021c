#include "posecast/core/bvh.h"

#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <optional>
#include <span>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "posecast/core/file_io.h"
#include "posecast/core/rotation.h"
#include "posecast/core/skeleton.h"
#include "posecast/core/str_cat.h"
#include "text_scanner.h"

namespace posecast {
namespace {

using internal::ParseDouble;
using internal::ParseInt;
using internal::Quote;
using internal::TextScanner;
using internal::Trim;

// Bounds that keep allocation and arithmetic sane on hostile input; real files are far below.
constexpr long long kMaxFrames = 100'000'000;
// Values beyond this are not physical in any unit, and keeping them bounded guarantees that
// scaling to metres and back never overflows to infinity.
constexpr double kMaxMagnitude = 1e15;
// Pre-rotations closer to identity than this are treated as identity by the writer (the
// resulting position error is below 1e-12 m per metre of bone).
constexpr double kIdentityTolerance = 1e-12;
// Significant digits written: 1e-12 relative, far finer than 0.001 mm or 1e-6 degree.
constexpr int kWriteDigits = 12;

constexpr std::string_view kChannelNames[6] = {"Xposition", "Yposition", "Zposition",
                                               "Xrotation", "Yrotation", "Zrotation"};

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    const unsigned char x = static_cast<unsigned char>(a[i]);
    const unsigned char y = static_cast<unsigned char>(b[i]);
    if (std::tolower(x) != std::tolower(y)) return false;
  }
  return true;
}

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Whitespace-separated tokens where braces always stand alone: "JOINT Hips{" occurs in the wild.
void LexHierarchyLine(std::string_view line, std::vector<std::string_view>* tokens) {
  tokens->clear();
  size_t i = 0;
  while (i < line.size()) {
    if (IsBlank(line[i])) {
      ++i;
      continue;
    }
    if (line[i] == '{' || line[i] == '}') {
      tokens->push_back(line.substr(i, 1));
      ++i;
      continue;
    }
    const size_t start = i;
    while (i < line.size() && !IsBlank(line[i]) && line[i] != '{' && line[i] != '}') ++i;
    tokens->push_back(line.substr(start, i - start));
  }
}

bool Is(std::string_view token, std::string_view keyword) {
  return EqualsIgnoreCase(token, keyword);
}

std::optional<DofType> ParseChannel(std::string_view name) {
  for (int t = 0; t < 6; ++t) {
    if (EqualsIgnoreCase(name, kChannelNames[t])) return static_cast<DofType>(t);
  }
  return std::nullopt;
}

// Rotation order for a joint whose rotation channels name `axes` (0–3 of them, distinct) in
// matrix product order: the listed axes stay in sequence, missing ones follow.
EulerOrder OrderForAxes(const std::vector<Axis>& axes) {
  std::array<Axis, 3> full;
  int n = 0;
  for (Axis a : axes) full[n++] = a;
  for (Axis a : {Axis::kX, Axis::kY, Axis::kZ}) {
    bool present = false;
    for (int k = 0; k < static_cast<int>(axes.size()); ++k) present |= axes[k] == a;
    if (!present) full[n++] = a;
  }
  if (axes.empty()) return EulerOrder::kZYX;
  return *EulerOrderFromAxes(full[0], full[1], full[2]);
}

struct Block {
  bool end_site = false;
  int index = 0;  // joint or end-site index
  int open_line = 0;
  bool has_offset = false;
  bool has_channels = false;
  bool has_children = false;
};

struct PendingEndSite {
  int parent = 0;
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();
};

class BvhParser {
 public:
  BvhParser(std::string_view text, std::string_view source, double length_to_m)
      : scanner_(text, source), text_size_(text.size()), length_to_m_(length_to_m) {}

  absl::StatusOr<Motion> Parse() {
    if (absl::Status s = ParseHierarchy(); !s.ok()) return s;
    if (absl::Status s = ParseMotion(); !s.ok()) return s;
    return Build();
  }

 private:
  std::string BlockName(const Block& b) const {
    if (b.end_site) return StrCat("End Site of '", joints_[end_sites_[b.index].parent].name, "'");
    return StrCat("joint '", joints_[b.index].name, "'");
  }

  absl::Status NumberError(std::string_view token) const {
    double v = 0;
    if (ParseDouble(token, &v)) {
      return scanner_.Error(
          StrCat("expected a number of magnitude at most 1e15, found ", Quote(token)));
    }
    return scanner_.Error(StrCat("expected a number, found ", Quote(token)));
  }

  static bool ParseValue(std::string_view token, double* value) {
    return ParseDouble(token, value) && std::abs(*value) <= kMaxMagnitude;
  }

  // Opens ROOT/JOINT `tokens[*i]`: the name must follow on the same line.
  absl::Status StartJoint(const std::vector<std::string_view>& tokens, size_t* i, int parent) {
    const std::string_view keyword = tokens[*i];
    if (*i + 1 >= tokens.size() || tokens[*i + 1] == "{" || tokens[*i + 1] == "}") {
      return scanner_.Error(StrCat("expected a joint name after ", keyword));
    }
    ++*i;
    std::string name(tokens[*i]);
    auto [it, inserted] = joint_lines_.emplace(name, scanner_.line_number());
    if (!inserted) {
      return scanner_.Error(StrCat("expected unique joint names, ", Quote(name),
                                   " repeats (first at line ", it->second, ")"));
    }
    RawJoint joint;
    joint.name = std::move(name);
    joint.parent = parent;
    joints_.push_back(std::move(joint));
    joint_axes_.emplace_back();
    pending_ = Block{false, static_cast<int>(joints_.size()) - 1, scanner_.line_number()};
    return absl::OkStatus();
  }

  absl::Status ParseOffset(const std::vector<std::string_view>& tokens, size_t* i,
                           Eigen::Vector3d* offset_m) {
    size_t count = 0;
    while (*i + 1 + count < tokens.size() && tokens[*i + 1 + count] != "{" &&
           tokens[*i + 1 + count] != "}") {
      ++count;
    }
    if (count != 3) {
      return scanner_.Error(
          StrCat("expected OFFSET followed by 3 numbers, found ", count, " values"));
    }
    for (int k = 0; k < 3; ++k) {
      double v = 0;
      const std::string_view token = tokens[*i + 1 + k];
      if (!ParseValue(token, &v)) return NumberError(token);
      (*offset_m)[k] = v * length_to_m_;
    }
    *i += 3;
    return absl::OkStatus();
  }

  absl::Status ParseChannels(const std::vector<std::string_view>& tokens, size_t* i, int j) {
    long long n = -1;
    if (*i + 1 >= tokens.size() || !ParseInt(tokens[*i + 1], &n) || n < 0 || n > 6) {
      return scanner_.Error(
          StrCat("expected CHANNELS followed by a channel count from 0 to 6, found ",
                 *i + 1 < tokens.size() ? Quote(tokens[*i + 1]) : std::string("nothing")));
    }
    size_t names = 0;
    while (*i + 2 + names < tokens.size() && tokens[*i + 2 + names] != "{" &&
           tokens[*i + 2 + names] != "}") {
      ++names;
    }
    if (names != static_cast<size_t>(n)) {
      return scanner_.Error(
          StrCat("expected ", n, " channel names after CHANNELS ", n, ", found ", names));
    }
    bool seen[6] = {false, false, false, false, false, false};
    RawJoint& joint = joints_[j];
    for (long long k = 0; k < n; ++k) {
      const std::string_view token = tokens[*i + 2 + k];
      const std::optional<DofType> type = ParseChannel(token);
      if (!type) {
        return scanner_.Error(StrCat(
            "expected a channel name (Xposition, Yposition, Zposition, Xrotation, Yrotation or "
            "Zrotation), found ",
            Quote(token)));
      }
      const int t = static_cast<int>(*type);
      if (seen[t]) {
        return scanner_.Error(
            StrCat("expected each channel at most once per joint, ", kChannelNames[t], " repeats"));
      }
      seen[t] = true;
      joint.dofs.push_back(RawDof{*type});
      if (IsRotation(*type)) joint_axes_[j].push_back(DofAxis(*type));
      scales_.push_back(IsRotation(*type) ? kPi / 180.0 : length_to_m_);
    }
    joint.rotation_order = OrderForAxes(joint_axes_[j]);
    *i += 1 + n;
    return absl::OkStatus();
  }

  absl::Status CloseBlock() {
    const Block& b = stack_.back();
    if (!b.has_offset) {
      return scanner_.Error(StrCat("expected OFFSET in ", BlockName(b), " (opened at line ",
                                   b.open_line, ") before '}'"));
    }
    stack_.pop_back();
    if (stack_.empty()) root_closed_ = true;
    return absl::OkStatus();
  }

  // A token inside a joint or End Site block.
  absl::Status BlockToken(const std::vector<std::string_view>& tokens, size_t* i) {
    const std::string_view token = tokens[*i];
    Block& b = stack_.back();
    if (token == "}") return CloseBlock();
    if (Is(token, "OFFSET")) {
      if (b.has_offset) {
        return scanner_.Error(StrCat("expected one OFFSET in ", BlockName(b)));
      }
      b.has_offset = true;
      return ParseOffset(tokens, i,
                         b.end_site ? &end_sites_[b.index].offset_m : &joints_[b.index].offset_m);
    }
    if (b.end_site) {
      return scanner_.Error(
          StrCat("expected OFFSET or '}' in ", BlockName(b), ", found ", Quote(token)));
    }
    if (Is(token, "CHANNELS")) {
      if (b.has_channels) {
        return scanner_.Error(StrCat("expected one CHANNELS line in ", BlockName(b)));
      }
      if (b.has_children) {
        // Frame values follow the order in which CHANNELS lines appear; a joint's channels must
        // precede its children's for the pose layout (parent before child) to match.
        return scanner_.Error(
            StrCat("expected CHANNELS of ", BlockName(b), " before its first JOINT or End Site"));
      }
      b.has_channels = true;
      return ParseChannels(tokens, i, b.index);
    }
    if (Is(token, "JOINT")) {
      b.has_children = true;
      return StartJoint(tokens, i, b.index);
    }
    if (Is(token, "End")) {
      if (*i + 1 >= tokens.size() || !Is(tokens[*i + 1], "Site")) {
        return scanner_.Error("expected 'End Site'");
      }
      ++*i;
      b.has_children = true;
      end_sites_.push_back(PendingEndSite{b.index});
      pending_ = Block{true, static_cast<int>(end_sites_.size()) - 1, scanner_.line_number()};
      return absl::OkStatus();
    }
    if (Is(token, "MOTION")) {
      return scanner_.Error(StrCat("expected '}' closing ", BlockName(b), " (opened at line ",
                                   b.open_line, ") before MOTION (unbalanced braces)"));
    }
    if (token == "{") {
      return scanner_.Error(StrCat("expected JOINT, End Site, OFFSET, CHANNELS or '}' in ",
                                   BlockName(b), ", found '{' (unbalanced braces)"));
    }
    return scanner_.Error(StrCat("expected JOINT, End Site, OFFSET, CHANNELS or '}' in ",
                                 BlockName(b), ", found ", Quote(token)));
  }

  absl::Status ParseHierarchy() {
    std::vector<std::string_view> tokens;
    bool seen_hierarchy = false;
    while (scanner_.NextLine()) {
      std::string_view line = scanner_.line();
      if (scanner_.line_number() == 1 && line.starts_with("\xEF\xBB\xBF")) {
        line.remove_prefix(3);  // UTF-8 byte order mark
      }
      LexHierarchyLine(line, &tokens);
      for (size_t i = 0; i < tokens.size(); ++i) {
        const std::string_view token = tokens[i];
        if (!seen_hierarchy) {
          if (!Is(token, "HIERARCHY")) {
            return scanner_.Error(StrCat("expected HIERARCHY, found ", Quote(token)));
          }
          seen_hierarchy = true;
          continue;
        }
        if (pending_) {
          if (token != "{") {
            return scanner_.Error(StrCat("expected '{' after ",
                                         pending_->end_site ? "End Site" : "the joint name",
                                         ", found ", Quote(token)));
          }
          stack_.push_back(*pending_);
          pending_.reset();
          continue;
        }
        if (!stack_.empty()) {
          if (absl::Status s = BlockToken(tokens, &i); !s.ok()) return s;
          continue;
        }
        if (!root_closed_) {
          if (!Is(token, "ROOT")) {
            return scanner_.Error(StrCat("expected ROOT, found ", Quote(token)));
          }
          if (absl::Status s = StartJoint(tokens, &i, -1); !s.ok()) return s;
          continue;
        }
        if (Is(token, "MOTION")) {
          if (i + 1 != tokens.size()) {
            return scanner_.Error(
                StrCat("expected nothing after MOTION, found ", Quote(tokens[i + 1])));
          }
          return absl::OkStatus();
        }
        if (Is(token, "ROOT")) {
          return scanner_.Error(
              "expected MOTION after the hierarchy, found a second ROOT (only one skeleton per "
              "file is supported)");
        }
        if (token == "}") {
          return scanner_.Error(
              "expected MOTION, found '}' without a matching '{' (unbalanced braces)");
        }
        return scanner_.Error(StrCat("expected MOTION after the hierarchy, found ", Quote(token)));
      }
    }
    if (!seen_hierarchy) return scanner_.Error("expected HIERARCHY, found end of file");
    if (pending_) return scanner_.Error("expected '{', found end of file");
    if (!stack_.empty()) {
      const Block& b = stack_.back();
      return scanner_.Error(StrCat("expected '}' closing ", BlockName(b), " (opened at line ",
                                   b.open_line, "), found end of file (unbalanced braces)"));
    }
    if (joints_.empty()) return scanner_.Error("expected ROOT, found end of file");
    return scanner_.Error("expected MOTION after the hierarchy, found end of file");
  }

  // Next non-blank line, or false at end of text.
  bool NextContentLine() {
    while (scanner_.NextLine()) {
      if (!Trim(scanner_.line()).empty()) return true;
    }
    return false;
  }

  // "<label>: <value>" with the label compared case-insensitively and blanks collapsed.
  static std::optional<std::string_view> LabelledValue(std::string_view line,
                                                       std::string_view label) {
    const size_t colon = line.find(':');
    if (colon == std::string_view::npos) return std::nullopt;
    std::string_view head = Trim(line.substr(0, colon));
    std::string collapsed;
    for (size_t k = 0; k < head.size(); ++k) {
      if (IsBlank(head[k])) {
        if (!collapsed.empty() && collapsed.back() != ' ') collapsed.push_back(' ');
      } else {
        collapsed.push_back(head[k]);
      }
    }
    if (!EqualsIgnoreCase(collapsed, label)) return std::nullopt;
    return Trim(line.substr(colon + 1));
  }

  absl::Status ParseMotion() {
    if (!NextContentLine()) return scanner_.Error("expected 'Frames: <count>', found end of file");
    const std::optional<std::string_view> frames_text = LabelledValue(scanner_.line(), "Frames");
    if (!frames_text) {
      return scanner_.Error(
          StrCat("expected 'Frames: <count>', found ", Quote(Trim(scanner_.line()))));
    }
    long long frames = -1;
    if (!ParseInt(*frames_text, &frames) || frames < 0 || frames > kMaxFrames) {
      return scanner_.Error(StrCat("expected a frame count from 0 to ", kMaxFrames,
                                   " after 'Frames:', found ", Quote(*frames_text)));
    }
    if (!NextContentLine()) {
      return scanner_.Error("expected 'Frame Time: <seconds>', found end of file");
    }
    const std::optional<std::string_view> time_text = LabelledValue(scanner_.line(), "Frame Time");
    if (!time_text) {
      return scanner_.Error(
          StrCat("expected 'Frame Time: <seconds>', found ", Quote(Trim(scanner_.line()))));
    }
    double frame_time = 0;
    if (!ParseDouble(*time_text, &frame_time) || !(frame_time > 0) ||
        !std::isfinite(1.0 / frame_time)) {
      return scanner_.Error(
          StrCat("expected a positive, finite frame time in seconds, found ", Quote(*time_text)));
    }
    fps_ = 1.0 / frame_time;
    const double rounded = std::round(fps_);
    if (rounded > 0 && std::abs(fps_ - rounded) <= 1e-3 * fps_) fps_ = rounded;

    const size_t channels = scales_.size();
    if (channels == 0) return absl::OkStatus();  // no values to read; a motion without DOFs
    // Every value takes at least two bytes, so the text bounds what is worth reserving.
    poses_.reserve(std::min<size_t>(static_cast<size_t>(frames) * channels, text_size_ / 2 + 1));
    for (long long f = 0; f < frames; ++f) {
      if (!NextContentLine()) {
        return scanner_.Error(StrCat("expected ", frames, " frames (Frames: ", frames,
                                     "), found only ", f, " (truncated file)"));
      }
      const std::string_view line = scanner_.line();
      size_t count = 0;
      size_t i = 0;
      while (i < line.size()) {
        if (IsBlank(line[i])) {
          ++i;
          continue;
        }
        const size_t start = i;
        while (i < line.size() && !IsBlank(line[i])) ++i;
        const std::string_view token = line.substr(start, i - start);
        if (count < channels) {
          double v = 0;
          if (!ParseValue(token, &v)) {
            if (!ParseDouble(token, &v)) {
              return scanner_.Error(StrCat("expected a number in frame ", f + 1, " (value ",
                                           count + 1, "), found ", Quote(token)));
            }
            return NumberError(token);
          }
          poses_.push_back(v * scales_[count]);
        }
        ++count;
      }
      if (count != channels) {
        return scanner_.Error(StrCat("expected ", channels,
                                     " values per frame (the total channel count), found ", count,
                                     " in frame ", f + 1));
      }
    }
    if (NextContentLine()) {
      return scanner_.Error(StrCat("expected end of file after ", frames,
                                   " frames (Frames: ", frames, "), found more lines"));
    }
    return absl::OkStatus();
  }

  absl::StatusOr<Motion> Build() {
    RawSkeleton raw;
    raw.name = StemOf(scanner_.source());
    raw.units.length_to_m = length_to_m_;
    raw.units.angles_in_degrees = true;
    // End sites are unnamed in BVH; "<parent>_end", "<parent>_end2", … skipping joint names.
    std::unordered_set<std::string> used;
    for (const RawJoint& j : joints_) used.insert(j.name);
    std::vector<int> next_suffix(joints_.size(), 1);
    for (const PendingEndSite& e : end_sites_) {
      const std::string base = joints_[e.parent].name + "_end";
      std::string name;
      int& k = next_suffix[e.parent];
      do {
        name = k == 1 ? base : StrCat(base, k);
        ++k;
      } while (used.count(name) > 0);
      used.insert(name);
      raw.end_sites.push_back(RawEndSite{std::move(name), e.parent, e.offset_m});
    }
    raw.joints = std::move(joints_);
    absl::StatusOr<Skeleton> skeleton = BuildSkeleton(std::move(raw));
    if (!skeleton.ok()) {
      return absl::InvalidArgumentError(
          StrCat(scanner_.source(), ": ", skeleton.status().message()));
    }
    Motion motion;
    motion.name = StemOf(scanner_.source());
    motion.skeleton = *std::move(skeleton);
    motion.fps = fps_;
    motion.poses = std::move(poses_);
    return motion;
  }

  TextScanner scanner_;
  size_t text_size_;
  double length_to_m_;
  std::vector<RawJoint> joints_;
  std::vector<std::vector<Axis>> joint_axes_;
  std::unordered_map<std::string, int> joint_lines_;
  std::vector<PendingEndSite> end_sites_;
  std::vector<double> scales_;  // per channel: file value → metres or radians
  std::vector<Block> stack_;
  std::optional<Block> pending_;  // ROOT/JOINT/End Site seen, '{' not yet
  bool root_closed_ = false;
  double fps_ = 0;
  std::vector<double> poses_;
};

// ---- Writing ----

void AppendNumber(double value, std::string* out) {
  char buffer[40];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value,
                                    std::chars_format::general, kWriteDigits);
  out->append(buffer, result.ptr);
}

// For values computed through rotations: rounding noise such as 1e-15 is written as 0 (the
// change is below 1e-11 m and 1e-9 degree).
void AppendComputed(double value, std::string* out) {
  AppendNumber(std::abs(value) < 1e-9 ? 0.0 : value, out);
}

void AppendIndent(int depth, std::string* out) { out->append(2 * depth, ' '); }

bool NearIdentity(const Eigen::Quaterniond& q) { return q.vec().norm() <= kIdentityTolerance; }

// The BVH name of a joint: one token without braces.
std::string TokenName(const std::string& name, int j) {
  std::string out;
  for (char c : name) {
    const unsigned char u = static_cast<unsigned char>(c);
    out.push_back(u <= 0x20 || u == 0x7f || c == '{' || c == '}' ? '_' : c);
  }
  if (out.empty()) out = StrCat("joint", j);
  return out;
}

// Every joint's BVH name, unique: names that are tokens already are kept; a name that had to be
// changed (or an empty one) gets a "_2", "_3", ... suffix when the change made it collide with
// another joint's name ("left hand" next to "left_hand").
std::vector<std::string> UniqueTokenNames(const Skeleton& s) {
  const int n = s.num_joints();
  std::vector<std::string> names(n);
  std::unordered_set<std::string> used;
  for (int j = 0; j < n; ++j) {
    if (TokenName(s.joint(j).name, j) == s.joint(j).name) used.insert(names[j] = s.joint(j).name);
  }
  for (int j = 0; j < n; ++j) {
    if (!names[j].empty()) continue;
    const std::string base = TokenName(s.joint(j).name, j);
    std::string name = base;
    for (int k = 2; used.count(name) > 0; ++k) name = StrCat(base, "_", k);
    used.insert(names[j] = name);
  }
  return names;
}

struct WriteChannel {
  DofType type;
  int dof;  // pose index (exact joints only); -1: a rotation the joint lacks, written as 0
};

struct JointPlan {
  // Exact joints write their own DOFs, values copied; the others write re-expressed channels.
  bool exact = true;
  std::vector<WriteChannel> channels;
  bool position = false;  // re-expressed: Xposition Yposition Zposition
  bool rotation = false;  // re-expressed: three rotation channels in rotation_order
  Eigen::Quaterniond global_rest = Eigen::Quaterniond::Identity();  // Q_j
  Eigen::Quaterniond parent_rest = Eigen::Quaterniond::Identity();  // Q_parent
};

JointPlan PlanJoint(const Skeleton& s, int j, const Eigen::Quaterniond& parent_rest) {
  JointPlan plan;
  const RawJoint& joint = s.joint(j);
  plan.parent_rest = parent_rest;
  plan.global_rest = (parent_rest * joint.pre_rotation).normalized();
  bool has_translation = false;
  bool has_rotation = false;
  for (const RawDof& dof : joint.dofs) {
    (IsRotation(dof.type) ? has_rotation : has_translation) = true;
  }
  plan.exact = NearIdentity(plan.global_rest) && (!has_translation || NearIdentity(parent_rest));
  if (!plan.exact) {
    plan.position = has_translation;
    plan.rotation = has_rotation;
    return plan;
  }
  // BVH composes rotation channels in listed order, so the DOFs can be listed as they are only
  // when their axes already follow rotation_order; otherwise list them in rotation_order.
  // Importers (Blender, MotionBuilder, Unity) accept only 0 or 3 rotation channels per joint,
  // so a 1- or 2-DOF joint gets all three axes of its rotation_order, the missing ones 0: a zero
  // angle is the identity in the product, so the rotation is unchanged.
  const std::array<Axis, 3> axes = EulerAxes(joint.rotation_order);
  int slot = 0;
  int rotations = 0;
  bool in_sequence = true;
  for (const RawDof& dof : joint.dofs) {
    if (!IsRotation(dof.type)) continue;
    ++rotations;
    while (slot < 3 && axes[slot] != DofAxis(dof.type)) ++slot;
    if (slot == 3) {
      in_sequence = false;
      continue;
    }
    ++slot;
  }
  if (rotations != 0 && rotations != 3) in_sequence = false;
  const int first = s.first_dof(j);
  for (int k = 0; k < s.dof_count(j); ++k) {
    const DofType type = joint.dofs[k].type;
    if (in_sequence || !IsRotation(type)) plan.channels.push_back({type, first + k});
  }
  if (!in_sequence) {
    for (int slot_k = 0; slot_k < 3; ++slot_k) {
      const int d = s.rotation_dofs(j)[slot_k];
      plan.channels.push_back({static_cast<DofType>(3 + static_cast<int>(axes[slot_k])), d});
    }
  }
  return plan;
}

}  // namespace

absl::StatusOr<Motion> ParseBvh(std::string_view text, std::string_view source,
                                double length_to_m) {
  if (!(length_to_m > 0) || !std::isfinite(length_to_m)) {
    return absl::InvalidArgumentError(
        StrCat(source, ": length_to_m must be positive and finite, got ", length_to_m));
  }
  BvhParser parser(text, source, length_to_m);
  return parser.Parse();
}

absl::StatusOr<Motion> ReadBvh(const std::string& path, double length_to_m) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  return ParseBvh(*bytes, path, length_to_m);
}

struct BvhWriter::Plan {
  Skeleton skeleton;
  double to_file = 1.0 / kBvhDefaultLengthToM;
  std::vector<JointPlan> joints;
  std::vector<int> order;  // joints in the order their channels appear
  std::vector<Eigen::Vector3d> previous_angles;
  std::string hierarchy;
};

BvhWriter::BvhWriter(const Skeleton& skeleton, double length_to_m)
    : plan_(std::make_unique<Plan>()) {
  if (!(length_to_m > 0) || !std::isfinite(length_to_m)) length_to_m = kBvhDefaultLengthToM;
  plan_->skeleton = skeleton;
  const Skeleton& s = plan_->skeleton;
  const int n = s.num_joints();
  plan_->to_file = 1.0 / length_to_m;
  const double to_file = plan_->to_file;
  std::string& out = plan_->hierarchy;
  out = "HIERARCHY\n";

  std::vector<JointPlan>& plans = plan_->joints;
  plans.resize(n);
  plan_->previous_angles.assign(n, Eigen::Vector3d::Zero());
  const std::vector<std::string> names = UniqueTokenNames(s);
  std::vector<std::vector<int>> end_sites(n);
  for (int e = 0; e < s.num_end_sites(); ++e) end_sites[s.end_site(e).parent].push_back(e);
  // Offsets moved by a rest rotation carry rounding noise; exact ones are written as they are.
  auto append_vector = [&](const Eigen::Vector3d& v_m, bool computed) {
    for (int k = 0; k < 3; ++k) {
      out.push_back(' ');
      if (computed) {
        AppendComputed(v_m[k] * to_file, &out);
      } else {
        AppendNumber(v_m[k] * to_file, &out);
      }
    }
  };
  auto append_header = [&](int j, int depth) {
    const RawJoint& joint = s.joint(j);
    const int p = s.parent(j);
    plans[j] = PlanJoint(s, j, p < 0 ? Eigen::Quaterniond::Identity() : plans[p].global_rest);
    const JointPlan& plan = plans[j];
    AppendIndent(depth, &out);
    StrAppend(&out, p < 0 ? "ROOT " : "JOINT ", names[j], "\n");
    AppendIndent(depth, &out);
    out += "{\n";
    AppendIndent(depth + 1, &out);
    out += "OFFSET";
    append_vector(plan.parent_rest * joint.offset_m, !NearIdentity(plan.parent_rest));
    out += "\n";
    AppendIndent(depth + 1, &out);
    if (plan.exact) {
      StrAppend(&out, "CHANNELS ", plan.channels.size());
      for (const WriteChannel& c : plan.channels) {
        StrAppend(&out, " ", kChannelNames[static_cast<int>(c.type)]);
      }
    } else {
      StrAppend(&out, "CHANNELS ", (plan.position ? 3 : 0) + (plan.rotation ? 3 : 0));
      if (plan.position) out += " Xposition Yposition Zposition";
      if (plan.rotation) {
        for (Axis a : EulerAxes(joint.rotation_order)) {
          StrAppend(&out, " ", kChannelNames[3 + static_cast<int>(a)]);
        }
      }
    }
    out += "\n";
  };

  // Depth-first with an explicit stack: skeletons can be deep chains.
  std::vector<int>& order = plan_->order;
  order.reserve(n);
  if (n > 0) {
    std::vector<std::pair<int, size_t>> stack = {{0, 0}};
    append_header(0, 0);
    order.push_back(0);
    while (!stack.empty()) {
      auto& [j, next] = stack.back();
      const std::span<const int> children = s.children(j);
      const int depth = static_cast<int>(stack.size());
      if (next < children.size()) {
        const int c = children[next++];
        append_header(c, depth);
        order.push_back(c);
        stack.push_back({c, 0});
        continue;
      }
      for (int e : end_sites[j]) {
        AppendIndent(depth, &out);
        out += "End Site\n";
        AppendIndent(depth, &out);
        out += "{\n";
        AppendIndent(depth + 1, &out);
        out += "OFFSET";
        append_vector(plans[j].global_rest * s.end_site(e).offset_m,
                      !NearIdentity(plans[j].global_rest));
        out += "\n";
        AppendIndent(depth, &out);
        out += "}\n";
      }
      AppendIndent(depth - 1, &out);
      out += "}\n";
      stack.pop_back();
    }
  }
}

BvhWriter::~BvhWriter() = default;
BvhWriter::BvhWriter(BvhWriter&&) noexcept = default;
BvhWriter& BvhWriter::operator=(BvhWriter&&) noexcept = default;

const std::string& BvhWriter::hierarchy() const { return plan_->hierarchy; }
const Skeleton& BvhWriter::skeleton() const { return plan_->skeleton; }

std::string BvhWriter::MotionHeader(int frames, double frame_time_s) {
  std::string out = StrCat("MOTION\nFrames: ", frames, "\nFrame Time: ");
  AppendNumber(frame_time_s, &out);
  out += "\n";
  return out;
}

void BvhWriter::AppendFrame(std::span<const double> pose, std::string* out_text) {
  const Skeleton& s = plan_->skeleton;
  const double to_file = plan_->to_file;
  std::string& out = *out_text;
  bool first_value = true;
  auto append_value = [&](double v, bool computed) {
    if (!first_value) out.push_back(' ');
    first_value = false;
    if (computed) {
      AppendComputed(v, &out);
    } else {
      AppendNumber(v, &out);
    }
  };
  for (int j : plan_->order) {
    const JointPlan& plan = plan_->joints[j];
    if (plan.exact) {
      for (const WriteChannel& c : plan.channels) {
        if (c.dof < 0) {
          append_value(0.0, false);
          continue;
        }
        append_value(IsRotation(c.type) ? RadToDeg(pose[c.dof]) : pose[c.dof] * to_file, false);
      }
      continue;
    }
    const RawJoint& joint = s.joint(j);
    if (plan.position) {
      Eigen::Vector3d t = joint.offset_m;
      const std::array<int, 3>& translation = s.translation_dofs(j);
      for (int k = 0; k < 3; ++k) {
        if (translation[k] >= 0) t[k] = pose[translation[k]];
      }
      const Eigen::Vector3d written = plan.parent_rest * t;
      for (int k = 0; k < 3; ++k) append_value(written[k] * to_file, true);
    }
    if (plan.rotation) {
      Eigen::Vector3d angles = Eigen::Vector3d::Zero();
      const std::array<int, 3>& rotation = s.rotation_dofs(j);
      for (int k = 0; k < 3; ++k) {
        if (rotation[k] >= 0) angles[k] = pose[rotation[k]];
      }
      // World-aligned rest frames: R = Q·E·Q⁻¹ (see bvh.h).
      const Eigen::Quaterniond r = plan.global_rest *
                                   EulerToQuaternion(joint.rotation_order, angles) *
                                   plan.global_rest.conjugate();
      Eigen::Vector3d& previous = plan_->previous_angles[j];
      previous = QuaternionToEulerNear(joint.rotation_order, r, previous);
      for (int k = 0; k < 3; ++k) append_value(RadToDeg(previous[k]), true);
    }
  }
  out += "\n";
}

std::string WriteBvh(const Motion& motion, double length_to_m) {
  BvhWriter writer(motion.skeleton, length_to_m);
  const int frames = motion.num_frames();
  std::string out = writer.hierarchy() + BvhWriter::MotionHeader(frames, 1.0 / motion.fps);
  for (int f = 0; f < frames; ++f) writer.AppendFrame(motion.frame(f), &out);
  return out;
}

}  // namespace posecast
