#include "posecast/core/amc.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "posecast/core/file_io.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"
#include "text_scanner.h"

namespace posecast {
namespace {

using internal::ParseDouble;
using internal::ParseInt;
using internal::Quote;
using internal::TextScanner;
using internal::Trim;

// Larger magnitudes are never real mocap values, and bounding them keeps unit conversions and
// written-back values finite. The bound is on the value as WriteAmc writes it (degrees, file
// length units), so a `:RADIANS` file is held to the same angles as a `:DEGREES` one.
constexpr double kMaxMagnitude = 1e15;
constexpr double kMaxRadians = kMaxMagnitude * kPi / 180.0;

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Walks the blank-separated tokens of a line without allocating.
class TokenCursor {
 public:
  explicit TokenCursor(std::string_view line) : line_(line) {}
  bool Next(std::string_view* token) {
    while (pos_ < line_.size() && IsBlank(line_[pos_])) ++pos_;
    if (pos_ == line_.size()) return false;
    const size_t start = pos_;
    while (pos_ < line_.size() && !IsBlank(line_[pos_])) ++pos_;
    *token = line_.substr(start, pos_ - start);
    return true;
  }
  int CountRemaining() {
    int n = 0;
    std::string_view token;
    while (Next(&token)) ++n;
    return n;
  }

 private:
  std::string_view line_;
  size_t pos_ = 0;
};

std::string DofList(const Skeleton& skeleton, int j) {
  std::string out;
  const int first = skeleton.first_dof(j);
  for (int k = 0; k < skeleton.dof_count(j); ++k) {
    if (k > 0) out.push_back(' ');
    out += DofTypeName(skeleton.dofs()[first + k].type);
  }
  return out;
}

std::string MissingBones(const Skeleton& skeleton, const std::vector<int>& seen_in_frame,
                         int frame_index) {
  constexpr int kMaxListed = 5;
  std::string out;
  int listed = 0;
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    if (skeleton.dof_count(j) == 0 || seen_in_frame[j] == frame_index) continue;
    if (listed == kMaxListed) {
      out += ", ...";
      break;
    }
    if (listed > 0) out += ", ";
    out += Quote(skeleton.joint_name(j));
    ++listed;
  }
  return out;
}

}  // namespace

absl::StatusOr<Motion> ParseAmc(std::string_view text, const Skeleton& skeleton,
                                std::string_view source, double fps) {
  if (!std::isfinite(fps) || !(fps > 0.0)) {
    return absl::InvalidArgumentError(
        StrCat(source, ": expected a positive finite fps, got ", fps));
  }
  const int num_joints = skeleton.num_joints();
  const int num_dofs = skeleton.num_dofs();
  std::unordered_map<std::string_view, int> joint_by_name;
  joint_by_name.reserve(num_joints);
  int bones_with_dofs = 0;
  for (int j = 0; j < num_joints; ++j) {
    joint_by_name.emplace(skeleton.joint_name(j), j);
    if (skeleton.dof_count(j) > 0) ++bones_with_dofs;
  }

  Motion motion;
  motion.name = StemOf(source);
  motion.skeleton = skeleton;
  motion.fps = fps;

  TextScanner scanner(text, source);
  bool angles_given = false;
  std::vector<double> scale;  // file value → metres / radians, per DOF
  bool radians = false;       // `:RADIANS`: angles are bounded by kMaxRadians
  std::vector<int> seen_in_frame(num_joints, -1);
  int frame_index = -1;
  long long frame_number = 0;
  int given = 0;
  // CMU files list the bones in the same order every frame; guessing the next bone from the
  // previous frame avoids most hash lookups.
  std::vector<int> previous_order;
  std::vector<int> current_order;

  auto set_scales = [&](bool degrees) {
    scale.resize(num_dofs);
    radians = !degrees;
    for (int d = 0; d < num_dofs; ++d) {
      scale[d] = IsRotation(skeleton.dofs()[d].type) ? (degrees ? kPi / 180.0 : 1.0)
                                                     : skeleton.units().length_to_m;
    }
  };

  while (scanner.NextLine()) {
    const std::string_view line = Trim(scanner.line());
    if (line.empty() || line.front() == '#') continue;
    if (line.front() == ':') {
      if (frame_index >= 0) {
        return scanner.Error(StrCat("expected a frame number or bone values, got ", Quote(line),
                                    " (keywords belong before the first frame)"));
      }
      if (line == ":FULLY-SPECIFIED") continue;
      if (line == ":DEGREES" || line == ":RADIANS") {
        const bool degrees = line == ":DEGREES";
        if (angles_given) {
          return scanner.Error("expected one of ':DEGREES' or ':RADIANS', given more than once");
        }
        angles_given = true;
        set_scales(degrees);
        continue;
      }
      return scanner.Error(
          StrCat("expected ':FULLY-SPECIFIED', ':DEGREES' or ':RADIANS', got ", Quote(line)));
    }

    TokenCursor cursor(line);
    std::string_view name;
    cursor.Next(&name);
    long long number;
    if (name.size() == line.size() && ParseInt(name, &number)) {
      if (frame_index >= 0) {
        if (given != bones_with_dofs) {
          return scanner.Error(StrCat("frame ", frame_number, " is incomplete: missing ",
                                      MissingBones(skeleton, seen_in_frame, frame_index)));
        }
        if (frame_number == std::numeric_limits<long long>::max() || number != frame_number + 1) {
          return scanner.Error(StrCat("expected frame number ", frame_number + 1,
                                      " (frames are contiguous), got ", number));
        }
      }
      if (frame_index == std::numeric_limits<int>::max() - 1) {
        return scanner.Error("expected fewer frames");
      }
      if (scale.empty()) set_scales(true);
      ++frame_index;
      frame_number = number;
      given = 0;
      previous_order.swap(current_order);
      current_order.clear();
      motion.poses.resize(motion.poses.size() + num_dofs, 0.0);
      continue;
    }
    if (frame_index < 0) {
      return scanner.Error(StrCat("expected a frame number before bone values, got ", Quote(name)));
    }

    int j = -1;
    if (given < static_cast<int>(previous_order.size()) &&
        skeleton.joint_name(previous_order[given]) == name) {
      j = previous_order[given];
    } else if (auto it = joint_by_name.find(name); it != joint_by_name.end()) {
      j = it->second;
    } else {
      return scanner.Error(StrCat("expected a frame number or a bone of skeleton ",
                                  Quote(skeleton.name()), ", got ", Quote(name)));
    }
    const int count = skeleton.dof_count(j);
    if (count == 0) {
      return scanner.Error(
          StrCat("expected a bone with DOFs; ", Quote(name), " has none in the skeleton"));
    }
    if (seen_in_frame[j] == frame_index) {
      return scanner.Error(StrCat("expected each bone once per frame; ", Quote(name),
                                  " is repeated in frame ", frame_number,
                                  " (missing frame number?)"));
    }
    const int first = skeleton.first_dof(j);
    double* out = motion.poses.data() + static_cast<size_t>(frame_index) * num_dofs + first;
    std::string_view token;
    for (int k = 0; k < count; ++k) {
      if (!cursor.Next(&token)) {
        return scanner.Error(StrCat("expected ", count, count == 1 ? " value" : " values",
                                    " for bone ", Quote(name), " (", DofList(skeleton, j),
                                    "), got ", k));
      }
      double value;
      const bool in_radians = radians && IsRotation(skeleton.dofs()[first + k].type);
      if (!ParseDouble(token, &value) ||
          std::abs(value) > (in_radians ? kMaxRadians : kMaxMagnitude) ||
          !std::isfinite(value * scale[first + k])) {
        return scanner.Error(
            StrCat("expected a finite number (magnitude at most 1e15", in_radians ? " degrees" : "",
                   ") for ", Quote(skeleton.dof_names()[first + k]), ", got ", Quote(token)));
      }
      out[k] = value * scale[first + k];
    }
    if (const int extra = cursor.CountRemaining(); extra > 0) {
      return scanner.Error(StrCat("expected ", count, count == 1 ? " value" : " values",
                                  " for bone ", Quote(name), " (", DofList(skeleton, j), "), got ",
                                  count + extra));
    }
    seen_in_frame[j] = frame_index;
    ++given;
    current_order.push_back(j);
  }
  if (frame_index >= 0 && given != bones_with_dofs) {
    return scanner.Error(StrCat("frame ", frame_number, " is incomplete at end of file: missing ",
                                MissingBones(skeleton, seen_in_frame, frame_index)));
  }
  return motion;
}

absl::StatusOr<Motion> ReadAmc(const std::string& path, const Skeleton& skeleton, double fps) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  return ParseAmc(*bytes, skeleton, path, fps);
}

absl::StatusOr<std::string> WriteAmc(const Motion& motion) {
  const Skeleton& skeleton = motion.skeleton;
  for (int j = 1; j < skeleton.num_joints(); ++j) {
    if (!skeleton.joint(j).asf) {
      return absl::InvalidArgumentError(StrCat(
          "WriteAmc: joint ", j, " ", Quote(skeleton.joint_name(j)),
          " has no ASF bone data (RawJoint::asf); only motions on ASF skeletons can be written"));
    }
  }
  const double length_to_m = skeleton.units().length_to_m;
  if (!std::isfinite(length_to_m) || !(length_to_m > 0.0)) {
    return absl::InvalidArgumentError(
        StrCat("WriteAmc: units.length_to_m must be positive, got ", length_to_m));
  }
  const int num_dofs = skeleton.num_dofs();
  if (num_dofs > 0 && motion.poses.size() % num_dofs != 0) {
    return absl::InvalidArgumentError(StrCat("WriteAmc: motion has ", motion.poses.size(),
                                             " pose values, not a multiple of ", num_dofs,
                                             " DOFs"));
  }
  std::vector<double> scale(num_dofs);
  for (int d = 0; d < num_dofs; ++d) {
    scale[d] = IsRotation(skeleton.dofs()[d].type) ? 180.0 / kPi : 1.0 / length_to_m;
  }
  std::string out = ":FULLY-SPECIFIED\n:DEGREES\n";
  out.reserve(out.size() + motion.poses.size() * 12 + motion.num_frames() * 256);
  char buffer[40];
  for (int f = 0; f < motion.num_frames(); ++f) {
    StrAppend(&out, f + 1, "\n");
    const std::span<const double> pose = motion.frame(f);
    for (int j = 0; j < skeleton.num_joints(); ++j) {
      const int count = skeleton.dof_count(j);
      if (count == 0) continue;
      out += skeleton.joint_name(j);
      const int first = skeleton.first_dof(j);
      for (int k = 0; k < count; ++k) {
        const double value = pose[first + k] * scale[first + k];
        if (!std::isfinite(value)) {
          return absl::InvalidArgumentError(StrCat("WriteAmc: frame ", f, " value of ",
                                                   Quote(skeleton.dof_names()[first + k]),
                                                   " is not finite"));
        }
        const int n = std::snprintf(buffer, sizeof(buffer), " %.10g", value);
        out.append(buffer, n);
      }
      out.push_back('\n');
    }
  }
  return out;
}

}  // namespace posecast
