#include "posecast/core/asf.h"

#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <tuple>
#include <unordered_map>
#include <utility>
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
using internal::Tokenize;
using internal::Trim;

// The Acclaim length unit is the inch divided by `:units length`.
constexpr double kInchM = 0.0254;
// Larger magnitudes are never real mocap values, and bounding them keeps unit conversions and
// written-back values finite.
constexpr double kMaxMagnitude = 1e15;
// CMU directions are unit to about 6e-7; anything further off is a corrupt file, not rounding.
constexpr double kDirectionNormTolerance = 1e-3;

// An `axis`/`orientation` rotation as written: three angles in file units, value i about
// letters[i], applied in the order of the letters.
struct AsfRotation {
  Eigen::Vector3d values = Eigen::Vector3d::Zero();
  std::string letters = "XYZ";
};

struct LimitPair {
  double min;
  double max;
};

struct BoneSpec {
  int begin_line = 0;
  int name_line = 0;
  std::optional<long long> id;
  std::optional<std::string> name;
  std::optional<Eigen::Vector3d> direction;
  std::optional<double> length;
  int length_line = 0;
  std::optional<AsfRotation> axis;
  int axis_line = 0;
  std::optional<std::vector<DofType>> dofs;
  std::optional<std::vector<LimitPair>> limits;  // file units
  std::optional<double> bodymass;
  std::optional<double> cofmass;
};

struct RootSpec {
  int line = 0;
  std::optional<std::vector<DofType>> order;
  std::optional<std::string> axis_letters;
  std::optional<Eigen::Vector3d> position;
  int position_line = 0;
  std::optional<Eigen::Vector3d> orientation;
};

struct HierarchyLine {
  int line = 0;
  std::vector<std::string_view> names;  // parent, then its children
};

std::string_view FirstToken(std::string_view trimmed) {
  const size_t end = trimmed.find_first_of(" \t\r\v\f");
  return trimmed.substr(0, end);
}

std::string ToUpper(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return out;
}

std::string ToLower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

bool ParseNumber(std::string_view token, double* value) {
  return ParseDouble(token, value) && std::abs(*value) <= kMaxMagnitude;
}

bool IsBlankOrComment(std::string_view trimmed) {
  return trimmed.empty() || trimmed.front() == '#';
}

std::optional<double> ParseLimitValue(std::string_view token) {
  const std::string lower = ToLower(token);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (lower == "inf" || lower == "+inf" || lower == "infinity" || lower == "+infinity") return kInf;
  if (lower == "-inf" || lower == "-infinity") return -kInf;
  double v;
  if (!ParseNumber(token, &v)) return std::nullopt;
  return v;
}

// Appends the "(min max)" pairs found in `text`; returns what was expected on failure.
std::optional<std::string> ParseLimitPairs(std::string_view text, std::vector<LimitPair>* out) {
  auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
  size_t i = 0;
  const size_t n = text.size();
  auto skip_blanks = [&] {
    while (i < n && blank(text[i])) ++i;
  };
  while (true) {
    skip_blanks();
    if (i == n) return std::nullopt;
    if (text[i] != '(') {
      return StrCat("expected '(' starting a limit pair \"(min max)\", got ",
                    Quote(text.substr(i)));
    }
    ++i;
    double v[2];
    for (int k = 0; k < 2; ++k) {
      skip_blanks();
      const size_t start = i;
      while (i < n && !blank(text[i]) && text[i] != ')' && text[i] != '(') ++i;
      const std::string_view token = text.substr(start, i - start);
      if (token.empty()) return std::string("expected two numbers in limit pair \"(min max)\"");
      const std::optional<double> value = ParseLimitValue(token);
      if (!value) {
        return StrCat(
            "expected a number (magnitude at most 1e15) or inf in limit pair "
            "\"(min max)\", got ",
            Quote(token));
      }
      v[k] = *value;
    }
    skip_blanks();
    if (i == n || text[i] != ')') {
      return std::string("expected ')' closing limit pair \"(min max)\"");
    }
    ++i;
    if (v[0] > v[1]) {
      return StrCat("expected limit min <= max, got (", v[0], " ", v[1], ")");
    }
    out->push_back({v[0], v[1]});
  }
}

// Three distinct axis letters in application order ("XYZ": X applied first), any case.
std::optional<std::string> ParseAxisLetters(std::string_view token) {
  std::string upper = ToUpper(token);
  if (!EulerOrderFromApplicationOrder(upper)) return std::nullopt;
  return upper;
}

Axis AxisOfLetter(char c) { return c == 'X' ? Axis::kX : (c == 'Y' ? Axis::kY : Axis::kZ); }
char LetterOfAxis(Axis axis) { return "XYZ"[static_cast<int>(axis)]; }

// An ASF rotation as (matrix-product order, angles in that order, radians).
std::pair<EulerOrder, Eigen::Vector3d> ToEuler(const AsfRotation& rotation, double to_rad) {
  const EulerOrder order = *EulerOrderFromApplicationOrder(rotation.letters);
  const std::array<Axis, 3> axes = EulerAxes(order);
  Eigen::Vector3d angles = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) {
    for (int i = 0; i < 3; ++i) {
      if (AxisOfLetter(rotation.letters[i]) == axes[k]) angles[k] = rotation.values[i] * to_rad;
    }
  }
  return {order, angles};
}

// ASF `dof`/`order` lists are in application order; the Euler order keeps the rotations present
// in that order. With fewer than three, the missing axes are free: prefer XYZ, CMU's usual order.
EulerOrder RotationOrderFor(const std::vector<RawDof>& dofs) {
  std::string letters;
  for (const RawDof& dof : dofs) {
    if (IsRotation(dof.type)) letters.push_back(LetterOfAxis(DofAxis(dof.type)));
  }
  const std::string_view xyz = "XYZ";
  size_t at = 0;
  bool subsequence = true;
  for (char c : letters) {
    at = xyz.find(c, at);
    if (at == std::string_view::npos) {
      subsequence = false;
      break;
    }
    ++at;
  }
  if (subsequence) return EulerOrder::kZYX;
  for (char c : xyz) {
    if (letters.find(c) == std::string::npos) letters.push_back(c);
  }
  return *EulerOrderFromApplicationOrder(letters);
}

class AsfParser {
 public:
  AsfParser(std::string_view text, std::string_view source) : scanner_(text, source) {}

  absl::StatusOr<Skeleton> Parse() {
    std::unordered_map<std::string, int> section_lines;
    while (scanner_.NextLine()) {
      const std::string_view line = Trim(scanner_.line());
      if (IsBlankOrComment(line)) continue;
      const std::string_view keyword = FirstToken(line);
      if (line.front() != ':') {
        return scanner_.Error(
            StrCat("expected a section keyword (':version', ':name', ':units', ':documentation', "
                   "':root', ':bonedata', ':hierarchy'), got ",
                   Quote(keyword)));
      }
      auto [it, inserted] = section_lines.emplace(std::string(keyword), scanner_.line_number());
      if (!inserted) {
        return scanner_.Error(StrCat("expected each section once; '", keyword,
                                     "' was already given at line ", it->second));
      }
      const std::vector<std::string_view> tokens = Tokenize(line);
      absl::Status status;
      if (keyword == ":version") {
        if (tokens.size() != 2) {
          return scanner_.Error("expected one version number after ':version'");
        }
      } else if (keyword == ":name") {
        name_ = std::string(Trim(line.substr(keyword.size())));
      } else if (keyword == ":documentation") {
        SkipDocumentation();
      } else if (keyword == ":units" || keyword == ":root" || keyword == ":bonedata" ||
                 keyword == ":hierarchy") {
        if (tokens.size() != 1) {
          return scanner_.Error(
              StrCat("expected nothing after '", keyword, "', got ", Quote(tokens[1])));
        }
        if (keyword == ":units") {
          status = ParseUnits();
        } else if (keyword == ":root") {
          status = ParseRoot();
        } else if (keyword == ":bonedata") {
          status = ParseBonedata();
        } else {
          status = ParseHierarchy();
        }
      } else {
        return scanner_.Error(
            StrCat("expected a known section (':version', ':name', ':units', ':documentation', "
                   "':root', ':bonedata', ':hierarchy'), got ",
                   Quote(keyword)));
      }
      if (!status.ok()) return status;
    }
    last_line_ = scanner_.line_number();
    return Build();
  }

 private:
  // Parses tokens[1..] as exactly `count` finite numbers.
  absl::Status Numbers(const std::vector<std::string_view>& tokens, size_t count, double* out) {
    const std::string_view what = tokens[0];
    if (tokens.size() - 1 != count) {
      return scanner_.Error(StrCat("expected ", count, count == 1 ? " number" : " numbers",
                                   " after '", what, "', got ", tokens.size() - 1));
    }
    for (size_t i = 0; i < count; ++i) {
      if (!ParseNumber(tokens[1 + i], &out[i])) {
        return scanner_.Error(StrCat("expected a finite number (magnitude at most 1e15) after '",
                                     what, "', got ", Quote(tokens[1 + i])));
      }
    }
    return absl::OkStatus();
  }

  absl::Status Vector(const std::vector<std::string_view>& tokens, Eigen::Vector3d* out) {
    double v[3];
    if (absl::Status s = Numbers(tokens, 3, v); !s.ok()) return s;
    *out = Eigen::Vector3d(v[0], v[1], v[2]);
    return absl::OkStatus();
  }

  absl::Status Repeated(std::string_view key, std::string_view where) {
    return scanner_.Error(StrCat("expected one '", key, "' ", where, ", got it again"));
  }

  // Reads the next non-blank, non-comment line; false at end of text.
  bool NextContentLine(std::string_view* trimmed) {
    while (scanner_.NextLine()) {
      *trimmed = Trim(scanner_.line());
      if (!IsBlankOrComment(*trimmed)) return true;
    }
    return false;
  }

  void SkipDocumentation() {
    while (scanner_.NextLine()) {
      const std::string_view line = Trim(scanner_.line());
      if (!line.empty() && line.front() == ':') {
        scanner_.PushBack();
        return;
      }
    }
  }

  absl::Status ParseUnits() {
    bool seen_mass = false, seen_length = false, seen_angle = false;
    std::string_view line;
    while (NextContentLine(&line)) {
      if (line.front() == ':') {
        scanner_.PushBack();
        break;
      }
      const std::vector<std::string_view> tokens = Tokenize(line);
      const std::string_view key = tokens[0];
      if (key == "mass") {
        if (seen_mass) return Repeated(key, "in :units");
        seen_mass = true;
        double mass;
        if (absl::Status s = Numbers(tokens, 1, &mass); !s.ok()) return s;
      } else if (key == "length") {
        if (seen_length) return Repeated(key, "in :units");
        seen_length = true;
        if (absl::Status s = Numbers(tokens, 1, &units_length_); !s.ok()) return s;
        if (!(units_length_ > 0.0) || !std::isfinite(kInchM / units_length_)) {
          return scanner_.Error(
              StrCat("expected a positive 'length' unit, got ", Quote(tokens[1])));
        }
      } else if (key == "angle") {
        if (seen_angle) return Repeated(key, "in :units");
        seen_angle = true;
        if (tokens.size() != 2 || (tokens[1] != "deg" && tokens[1] != "rad")) {
          return scanner_.Error("expected 'angle deg' or 'angle rad'");
        }
        degrees_ = tokens[1] == "deg";
      } else {
        return scanner_.Error(
            StrCat("expected 'mass', 'length' or 'angle' in :units, got ", Quote(key)));
      }
    }
    return absl::OkStatus();
  }

  // Root `order` (any DOFs) or bone `dof` (rotations only).
  absl::Status DofList(const std::vector<std::string_view>& tokens, bool rotations_only,
                       std::vector<DofType>* out) {
    for (size_t i = 1; i < tokens.size(); ++i) {
      const std::optional<DofType> type = ParseDofType(tokens[i]);
      if (!type || (rotations_only && !IsRotation(*type))) {
        return scanner_.Error(
            StrCat("expected ",
                   rotations_only ? "rotation DOFs rx, ry, rz" : "DOFs TX, TY, TZ, RX, RY, RZ",
                   " after '", tokens[0], "', got ", Quote(tokens[i])));
      }
      for (DofType seen : *out) {
        if (seen == *type) {
          return scanner_.Error(StrCat("expected each DOF once after '", tokens[0], "', ",
                                       Quote(tokens[i]), " is repeated"));
        }
      }
      out->push_back(*type);
    }
    return absl::OkStatus();
  }

  absl::Status ParseRoot() {
    RootSpec root;
    root.line = scanner_.line_number();
    std::string_view line;
    while (NextContentLine(&line)) {
      if (line.front() == ':') {
        scanner_.PushBack();
        break;
      }
      const std::vector<std::string_view> tokens = Tokenize(line);
      const std::string_view key = tokens[0];
      if (key == "order") {
        if (root.order) return Repeated(key, "in :root");
        root.order.emplace();
        if (absl::Status s = DofList(tokens, false, &*root.order); !s.ok()) return s;
      } else if (key == "axis") {
        if (root.axis_letters) return Repeated(key, "in :root");
        std::optional<std::string> letters;
        if (tokens.size() == 2) letters = ParseAxisLetters(tokens[1]);
        if (!letters) {
          return scanner_.Error(
              "expected 'axis' followed by three distinct letters X, Y, Z (e.g. 'axis XYZ')");
        }
        root.axis_letters = *letters;
      } else if (key == "position" || key == "orientation") {
        std::optional<Eigen::Vector3d>& field =
            key == "position" ? root.position : root.orientation;
        if (field) return Repeated(key, "in :root");
        field.emplace();
        if (absl::Status s = Vector(tokens, &*field); !s.ok()) return s;
        if (key == "position") root.position_line = scanner_.line_number();
      } else {
        return scanner_.Error(StrCat(
            "expected 'order', 'axis', 'position' or 'orientation' in :root, got ", Quote(key)));
      }
    }
    if (!root.order) return scanner_.ErrorAt(root.line, "expected 'order' in :root");
    if (!root.axis_letters) return scanner_.ErrorAt(root.line, "expected 'axis' in :root");
    root_ = std::move(root);
    return absl::OkStatus();
  }

  absl::Status ParseBonedata() {
    std::optional<BoneSpec> bone;
    std::string_view line;
    while (NextContentLine(&line)) {
      const std::vector<std::string_view> tokens = Tokenize(line);
      const std::string_view key = tokens[0];
      if (!bone) {
        if (line.front() == ':') {
          scanner_.PushBack();
          return absl::OkStatus();
        }
        if (key != "begin" || tokens.size() != 1) {
          return scanner_.Error(
              StrCat("expected 'begin' starting a bone in :bonedata, got ", Quote(key)));
        }
        bone.emplace();
        bone->begin_line = scanner_.line_number();
        continue;
      }
      if (key == "end" && tokens.size() == 1) {
        if (absl::Status s = FinishBone(std::move(*bone)); !s.ok()) return s;
        bone.reset();
        continue;
      }
      if (line.front() == ':' || key == "begin") {
        return scanner_.Error(StrCat("expected 'end' closing the bone that begins at line ",
                                     bone->begin_line, ", got ", Quote(key)));
      }
      if (absl::Status s = BoneField(tokens, line, &*bone); !s.ok()) return s;
    }
    if (bone) {
      return scanner_.Error(StrCat("expected 'end' closing the bone that begins at line ",
                                   bone->begin_line, " before the end of the file"));
    }
    return absl::OkStatus();
  }

  absl::Status BoneField(const std::vector<std::string_view>& tokens, std::string_view line,
                         BoneSpec* bone) {
    const std::string_view key = tokens[0];
    const int line_number = scanner_.line_number();
    if (key == "id") {
      if (bone->id) return Repeated(key, "per bone");
      long long id;
      if (tokens.size() != 2 || !ParseInt(tokens[1], &id) || id < 0 ||
          id > std::numeric_limits<int>::max()) {
        return scanner_.Error("expected 'id' followed by one non-negative integer");
      }
      bone->id = id;
    } else if (key == "name") {
      if (bone->name) return Repeated(key, "per bone");
      if (tokens.size() != 2) return scanner_.Error("expected 'name' followed by one name");
      if (tokens[1].front() == ':' || tokens[1].front() == '#') {
        return scanner_.Error(
            StrCat("expected a bone name not starting with ':' or '#', got ", Quote(tokens[1])));
      }
      bone->name = std::string(tokens[1]);
      bone->name_line = line_number;
    } else if (key == "direction") {
      if (bone->direction) return Repeated(key, "per bone");
      Eigen::Vector3d d;
      if (absl::Status s = Vector(tokens, &d); !s.ok()) return s;
      const double norm = d.norm();
      if (!(std::abs(norm - 1.0) <= kDirectionNormTolerance)) {
        return scanner_.Error(
            StrCat("expected a unit 'direction' vector, got one of length ", norm));
      }
      bone->direction = d / norm;
    } else if (key == "length") {
      if (bone->length) return Repeated(key, "per bone");
      double length;
      if (absl::Status s = Numbers(tokens, 1, &length); !s.ok()) return s;
      if (!(length > 0.0)) {
        return scanner_.Error(StrCat("expected a positive 'length', got ", Quote(tokens[1])));
      }
      bone->length = length;
      bone->length_line = line_number;
    } else if (key == "axis") {
      if (bone->axis) return Repeated(key, "per bone");
      std::optional<std::string> letters;
      if (tokens.size() == 5) letters = ParseAxisLetters(tokens[4]);
      if (!letters) {
        return scanner_.Error(
            "expected 'axis' followed by three angles and three distinct letters X, Y, Z "
            "(e.g. 'axis 0 0 20 XYZ')");
      }
      AsfRotation axis;
      axis.letters = *letters;
      const std::vector<std::string_view> angles(tokens.begin(), tokens.begin() + 4);
      double v[3];
      if (absl::Status s = Numbers(angles, 3, v); !s.ok()) return s;
      axis.values = Eigen::Vector3d(v[0], v[1], v[2]);
      bone->axis = axis;
      bone->axis_line = line_number;
    } else if (key == "dof") {
      if (bone->dofs) return Repeated(key, "per bone");
      if (tokens.size() < 2) return scanner_.Error("expected at least one DOF after 'dof'");
      bone->dofs.emplace();
      if (absl::Status s = DofList(tokens, true, &*bone->dofs); !s.ok()) return s;
    } else if (key == "limits") {
      if (bone->limits) return Repeated(key, "per bone");
      if (!bone->dofs) return scanner_.Error("expected 'dof' before 'limits'");
      bone->limits.emplace();
      if (auto error = ParseLimitPairs(line.substr(key.size()), &*bone->limits)) {
        return scanner_.Error(*error);
      }
      // Further pairs follow one per line.
      while (scanner_.NextLine()) {
        const std::string_view next = Trim(scanner_.line());
        if (next.empty() || next.front() != '(') {
          scanner_.PushBack();
          break;
        }
        if (auto error = ParseLimitPairs(next, &*bone->limits)) return scanner_.Error(*error);
      }
      if (bone->limits->size() != bone->dofs->size()) {
        return scanner_.ErrorAt(
            line_number, StrCat("expected ", bone->dofs->size(), " limit pairs (one per DOF), got ",
                                bone->limits->size()));
      }
    } else if (key == "bodymass" || key == "cofmass") {
      std::optional<double>& field = key == "bodymass" ? bone->bodymass : bone->cofmass;
      if (field) return Repeated(key, "per bone");
      double v;
      if (absl::Status s = Numbers(tokens, 1, &v); !s.ok()) return s;
      field = v;
    } else {
      return scanner_.Error(StrCat(
          "expected a bone field ('id', 'name', 'direction', 'length', 'axis', 'dof', 'limits', "
          "'bodymass', 'cofmass') or 'end', got ",
          Quote(key)));
    }
    return absl::OkStatus();
  }

  absl::Status FinishBone(BoneSpec bone) {
    const char* missing = !bone.id          ? "id"
                          : !bone.name      ? "name"
                          : !bone.direction ? "direction"
                          : !bone.length    ? "length"
                          : !bone.axis      ? "axis"
                                            : nullptr;
    if (missing != nullptr) {
      return scanner_.Error(
          StrCat("expected '", missing, "' in the bone that begins at line ", bone.begin_line));
    }
    if (*bone.name == "root") {
      return scanner_.ErrorAt(bone.name_line,
                              "expected a bone name other than 'root' (it names the :root)");
    }
    auto [it, inserted] = bone_index_.emplace(*bone.name, static_cast<int>(bones_.size()));
    if (!inserted) {
      return scanner_.ErrorAt(bone.name_line,
                              StrCat("expected unique bone names; ", Quote(*bone.name),
                                     " is already defined at line ", bones_[it->second].name_line));
    }
    bones_.push_back(std::move(bone));
    return absl::OkStatus();
  }

  absl::Status ParseHierarchy() {
    std::string_view line;
    if (!NextContentLine(&line) || Tokenize(line) != std::vector<std::string_view>{"begin"}) {
      return scanner_.Error("expected 'begin' after ':hierarchy'");
    }
    hierarchy_.emplace();
    while (NextContentLine(&line)) {
      std::vector<std::string_view> tokens = Tokenize(line);
      if (tokens.size() == 1 && tokens[0] == "end") {
        // Only blank lines and comments may separate it from the next section.
        if (NextContentLine(&line)) {
          if (line.front() != ':') {
            return scanner_.Error(
                StrCat("expected a section keyword after the :hierarchy 'end', got ",
                       Quote(FirstToken(line))));
          }
          scanner_.PushBack();
        }
        return absl::OkStatus();
      }
      if (line.front() == ':') {
        return scanner_.Error(
            StrCat("expected 'end' closing :hierarchy, got ", Quote(FirstToken(line))));
      }
      if (tokens.size() < 2) {
        return scanner_.Error(
            StrCat("expected a parent followed by its children, got only ", Quote(tokens[0])));
      }
      hierarchy_->push_back({scanner_.line_number(), std::move(tokens)});
    }
    return scanner_.Error("expected 'end' closing :hierarchy before the end of the file");
  }

  // Nodes: 0 is the root, 1 + i is bones_[i].
  absl::StatusOr<Skeleton> Build() {
    if (!root_) return scanner_.ErrorAt(last_line_, "expected a ':root' section");
    const double length_to_m = kInchM / units_length_;
    const double to_rad = degrees_ ? kPi / 180.0 : 1.0;
    const int num_nodes = static_cast<int>(bones_.size()) + 1;

    std::vector<int> parent(num_nodes, -1);
    std::vector<int> parent_line(num_nodes, 0);
    std::vector<std::vector<int>> children(num_nodes);
    if (!bones_.empty() && !hierarchy_) {
      return scanner_.ErrorAt(last_line_, "expected a ':hierarchy' section");
    }
    if (hierarchy_) {
      auto lookup = [&](std::string_view name) -> int {
        if (name == "root") return 0;
        auto it = bone_index_.find(std::string(name));
        return it == bone_index_.end() ? -1 : it->second + 1;
      };
      for (const HierarchyLine& h : *hierarchy_) {
        const int p = lookup(h.names[0]);
        if (p < 0) {
          return scanner_.ErrorAt(h.line, StrCat("expected 'root' or a bone from :bonedata "
                                                 "as parent, got ",
                                                 Quote(h.names[0])));
        }
        for (size_t k = 1; k < h.names.size(); ++k) {
          const int c = lookup(h.names[k]);
          if (c < 0) {
            return scanner_.ErrorAt(
                h.line, StrCat("expected a bone from :bonedata as child, got ", Quote(h.names[k])));
          }
          if (c == 0) return scanner_.ErrorAt(h.line, "expected 'root' not to be a child");
          if (parent[c] >= 0) {
            return scanner_.ErrorAt(h.line,
                                    StrCat("expected one parent per bone; ", Quote(h.names[k]),
                                           " already has a parent at line ", parent_line[c]));
          }
          parent[c] = p;
          parent_line[c] = h.line;
          children[p].push_back(c);
        }
      }
    }
    for (int b = 1; b < num_nodes; ++b) {
      if (parent[b] < 0) {
        return scanner_.ErrorAt(
            bones_[b - 1].name_line,
            StrCat("expected bone ", Quote(*bones_[b - 1].name), " to be a child in :hierarchy"));
      }
    }

    // Depth-first from the root, children in hierarchy order; nodes never reached form cycles.
    std::vector<int> order;
    order.reserve(num_nodes);
    std::vector<int> stack = {0};
    while (!stack.empty()) {
      const int node = stack.back();
      stack.pop_back();
      order.push_back(node);
      for (auto it = children[node].rbegin(); it != children[node].rend(); ++it) {
        stack.push_back(*it);
      }
    }
    if (static_cast<int>(order.size()) != num_nodes) {
      std::vector<bool> reached(num_nodes, false);
      for (int node : order) reached[node] = true;
      for (int b = 1; b < num_nodes; ++b) {
        if (!reached[b]) {
          return scanner_.ErrorAt(
              parent_line[b], StrCat("expected a hierarchy without cycles; bone ",
                                     Quote(*bones_[b - 1].name), " is not connected to 'root'"));
        }
      }
    }

    RawSkeleton raw;
    raw.name = name_;
    raw.units = {length_to_m, degrees_};
    raw.joints.reserve(num_nodes);
    std::vector<int> joint_of(num_nodes, -1);
    std::vector<Eigen::Quaterniond> axis_rotation(num_nodes);
    for (int node : order) {
      RawJoint joint;
      AsfBone asf;
      if (node == 0) {
        AsfRotation orientation;
        orientation.letters = *root_->axis_letters;
        if (root_->orientation) orientation.values = *root_->orientation;
        std::tie(asf.axis_order, asf.axis_rad) = ToEuler(orientation, to_rad);
        joint.name = "root";
        joint.offset_m = root_->position.value_or(Eigen::Vector3d::Zero()) * length_to_m;
        if (!joint.offset_m.allFinite()) {
          return scanner_.ErrorAt(root_->position_line,
                                  "expected a 'position' that is finite in metres");
        }
        for (DofType type : *root_->order) joint.dofs.push_back({type});
      } else {
        const BoneSpec& bone = bones_[node - 1];
        std::tie(asf.axis_order, asf.axis_rad) = ToEuler(*bone.axis, to_rad);
        asf.id = static_cast<int>(*bone.id);
        asf.direction = *bone.direction;
        asf.length_m = *bone.length * length_to_m;
        if (!std::isfinite(asf.length_m) || !(asf.length_m > 0.0)) {
          return scanner_.ErrorAt(bone.length_line,
                                  "expected a 'length' that is positive and finite in metres");
        }
        joint.name = *bone.name;
        const int p = parent[node];
        joint.parent = joint_of[p];
        if (p != 0) {
          const AsfBone& parent_asf = *raw.joints[joint.parent].asf;
          joint.offset_m =
              axis_rotation[p].conjugate() * (parent_asf.direction * parent_asf.length_m);
        }
        if (bone.dofs) {
          for (size_t k = 0; k < bone.dofs->size(); ++k) {
            RawDof dof{(*bone.dofs)[k]};
            if (bone.limits) {
              dof.limit_min = (*bone.limits)[k].min * to_rad;
              dof.limit_max = (*bone.limits)[k].max * to_rad;
            }
            joint.dofs.push_back(dof);
          }
        }
      }
      axis_rotation[node] = EulerToQuaternion(asf.axis_order, asf.axis_rad).normalized();
      joint.pre_rotation =
          node == 0 ? axis_rotation[0]
                    : (axis_rotation[parent[node]].conjugate() * axis_rotation[node]).normalized();
      joint.rotation_order = RotationOrderFor(joint.dofs);
      joint.asf = asf;
      joint_of[node] = static_cast<int>(raw.joints.size());
      raw.joints.push_back(std::move(joint));
    }

    for (int node : order) {
      if (node == 0 || !children[node].empty()) continue;
      const BoneSpec& bone = bones_[node - 1];
      std::string end_name = StrCat(*bone.name, "_end");
      if (auto it = bone_index_.find(end_name); it != bone_index_.end()) {
        return scanner_.ErrorAt(
            bones_[it->second].name_line,
            StrCat("expected no bone named ", Quote(end_name), ": it names the end site of ",
                   "leaf bone ", Quote(*bone.name)));
      }
      const AsfBone& asf = *raw.joints[joint_of[node]].asf;
      raw.end_sites.push_back({std::move(end_name), joint_of[node],
                               axis_rotation[node].conjugate() * (asf.direction * asf.length_m)});
    }

    absl::StatusOr<Skeleton> skeleton = BuildSkeleton(std::move(raw));
    if (!skeleton.ok()) {
      return scanner_.ErrorAt(last_line_,
                              StrCat("expected a valid skeleton: ", skeleton.status().message()));
    }
    return skeleton;
  }

  TextScanner scanner_;
  int last_line_ = 0;
  std::string name_;
  double units_length_ = 1.0;
  bool degrees_ = true;
  std::optional<RootSpec> root_;
  std::vector<BoneSpec> bones_;
  std::unordered_map<std::string, int> bone_index_;
  std::optional<std::vector<HierarchyLine>> hierarchy_;
};

// Shortest text that reads back as the same double ("inf" for infinities).
void AppendNumber(std::string* out, double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, result.ptr);
}

// A name the ASF grammar reads back as the same single token.
bool IsWritableName(std::string_view name) {
  if (name.empty() || name.front() == ':' || name.front() == '#') return false;
  return name.find_first_of(std::string_view(" \t\r\n\v\f\0", 7)) == std::string_view::npos;
}

absl::Status JointWriteError(const Skeleton& skeleton, int j, std::string_view what) {
  return absl::InvalidArgumentError(
      StrCat("WriteAsf: joint ", j, " ", Quote(skeleton.joint_name(j)), " ", what));
}

// ASF rotations are applied in `dof` order, so the joint's Euler order must apply its present
// rotation axes in its DOF order.
bool DofOrderMatchesRotationOrder(const RawJoint& joint) {
  std::string dof_letters;
  for (const RawDof& dof : joint.dofs) {
    if (IsRotation(dof.type)) dof_letters.push_back(LetterOfAxis(DofAxis(dof.type)));
  }
  const std::array<Axis, 3> axes = EulerAxes(joint.rotation_order);
  std::string applied;
  for (int k = 2; k >= 0; --k) {
    const char letter = LetterOfAxis(axes[k]);
    if (dof_letters.find(letter) != std::string::npos) applied.push_back(letter);
  }
  return applied == dof_letters;
}

// Writes "<angles in file order> <application-order letters>" for an Euler rotation.
void AppendRotation(std::string* out, EulerOrder order, const Eigen::Vector3d& angles_rad,
                    double from_rad, bool with_values) {
  const std::array<Axis, 3> axes = EulerAxes(order);
  if (with_values) {
    for (int i = 0; i < 3; ++i) {
      AppendNumber(out, angles_rad[2 - i] * from_rad);
      out->push_back(' ');
    }
  }
  for (int i = 0; i < 3; ++i) out->push_back(LetterOfAxis(axes[2 - i]));
}

}  // namespace

absl::StatusOr<Skeleton> ParseAsf(std::string_view text, std::string_view source) {
  return AsfParser(text, source).Parse();
}

absl::StatusOr<Skeleton> ReadAsf(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  return ParseAsf(*bytes, path);
}

absl::StatusOr<std::string> WriteAsf(const Skeleton& skeleton) {
  const SourceUnits& units = skeleton.units();
  if (!std::isfinite(units.length_to_m) || !(units.length_to_m > 0.0)) {
    return absl::InvalidArgumentError(
        StrCat("WriteAsf: units.length_to_m must be positive, got ", units.length_to_m));
  }
  // `:name` is the rest of its line, trimmed.
  if (skeleton.name().find('\n') != std::string::npos || Trim(skeleton.name()) != skeleton.name()) {
    return absl::InvalidArgumentError(
        "WriteAsf: the skeleton name must be one line without leading or trailing blanks");
  }
  if (skeleton.joint_name(0) != "root") {
    return JointWriteError(skeleton, 0, "is the root; ASF requires it to be named 'root'");
  }
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const RawJoint& joint = skeleton.joint(j);
    if (j > 0) {
      if (!joint.asf) {
        return JointWriteError(skeleton, j,
                               "has no ASF bone data (RawJoint::asf); only skeletons read from an "
                               "ASF can be written as ASF");
      }
      if (!IsWritableName(joint.name) || joint.name == "root") {
        return JointWriteError(skeleton, j, "has a name that cannot be written as an ASF bone");
      }
      for (const RawDof& dof : joint.dofs) {
        if (!IsRotation(dof.type)) {
          return JointWriteError(skeleton, j, "has a translation DOF; ASF bones only rotate");
        }
      }
    }
    if (!DofOrderMatchesRotationOrder(joint)) {
      return JointWriteError(
          skeleton, j,
          StrCat("has rotation order ", EulerOrderName(joint.rotation_order),
                 " that does not apply its rotation DOFs in their listed order, as ASF "
                 "requires"));
    }
  }

  const double to_file_length = 1.0 / units.length_to_m;
  const double from_rad = units.angles_in_degrees ? 180.0 / kPi : 1.0;
  std::string out;
  out += "# ASF written by posecast\n:version 1.10\n:name ";
  out += skeleton.name();
  out += "\n:units\n  mass 1.0\n  length ";
  AppendNumber(&out, kInchM / units.length_to_m);
  out += units.angles_in_degrees ? "\n  angle deg\n" : "\n  angle rad\n";
  out += ":documentation\n  written by posecast\n:root\n  order";
  const RawJoint& root = skeleton.joint(0);
  for (const RawDof& dof : root.dofs) {
    out.push_back(' ');
    out += ToUpper(DofTypeName(dof.type));
  }
  EulerOrder root_order = EulerOrder::kZYX;
  Eigen::Vector3d root_angles;
  if (root.asf) {
    root_order = root.asf->axis_order;
    root_angles = root.asf->axis_rad;
  } else {
    root_angles = QuaternionToEuler(root_order, root.pre_rotation);
  }
  out += "\n  axis ";
  AppendRotation(&out, root_order, root_angles, from_rad, false);
  out += "\n  position";
  for (int i = 0; i < 3; ++i) {
    out.push_back(' ');
    AppendNumber(&out, root.offset_m[i] * to_file_length);
  }
  out += "\n  orientation";
  for (int i = 0; i < 3; ++i) {
    out.push_back(' ');
    AppendNumber(&out, root_angles[2 - i] * from_rad);
  }
  out += "\n:bonedata\n";
  for (int j = 1; j < skeleton.num_joints(); ++j) {
    const RawJoint& joint = skeleton.joint(j);
    const AsfBone& asf = *joint.asf;
    StrAppend(&out, "  begin\n    id ", asf.id, "\n    name ", joint.name, "\n    direction");
    for (int i = 0; i < 3; ++i) {
      out.push_back(' ');
      AppendNumber(&out, asf.direction[i]);
    }
    out += "\n    length ";
    AppendNumber(&out, asf.length_m * to_file_length);
    out += "\n    axis ";
    AppendRotation(&out, asf.axis_order, asf.axis_rad, from_rad, true);
    out += "\n";
    if (!joint.dofs.empty()) {
      out += "    dof";
      for (const RawDof& dof : joint.dofs) StrAppend(&out, " ", DofTypeName(dof.type));
      out += "\n";
      for (size_t k = 0; k < joint.dofs.size(); ++k) {
        out += k == 0 ? "    limits (" : "           (";
        AppendNumber(&out, joint.dofs[k].limit_min * from_rad);
        out.push_back(' ');
        AppendNumber(&out, joint.dofs[k].limit_max * from_rad);
        out += ")\n";
      }
    }
    out += "  end\n";
  }
  out += ":hierarchy\n  begin\n";
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const std::span<const int> children = skeleton.children(j);
    if (children.empty()) continue;
    StrAppend(&out, "    ", skeleton.joint_name(j));
    for (int c : children) StrAppend(&out, " ", skeleton.joint_name(c));
    out += "\n";
  }
  out += "  end\n";
  return out;
}

}  // namespace posecast
