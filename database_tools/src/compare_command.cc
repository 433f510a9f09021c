// posecast-db compare: joint position and angle errors between two motions.
#include <algorithm>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "flags.h"
#include "inputs.h"
#include "posecast/core/compare.h"
#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {
namespace {

const CommandSpec& CompareSpec() {
  static const CommandSpec* const kSpec = new CommandSpec{
      "compare",
      "Usage: posecast-db compare [--json] [--worst N] A B\n"
      "\n"
      "Compares two motions joint by joint (matched by name): mean and max joint position\n"
      "error in millimetres (over the joints and end sites both have) and the mean absolute\n"
      "angle error in degrees per rotation DOF both have. Each of A and B is a motion file\n"
      "(.amc with its ASF found as in 'import', .bvh), DB:SEQUENCE or builtin:LABEL (a\n"
      "procedural default motion: walk, run, boxing, golf, basketball). When frame rates differ,\n"
      "B is resampled to A's rate; frames beyond the shorter motion are not compared.\n"
      "\n"
      "Options:\n"
      "  --json      print JSON (includes the per-frame position error)\n"
      "  --worst N   how many of the worst DOFs to list in text output (default 5)\n"
      "  --amc-fps N frame rate of AMC files (default 120)\n"
      "  --help      show this help\n"
      "\n"
      "Examples:\n"
      "  posecast-db compare cmu.pcdb:02_01 exported/02_01.bvh\n"
      "  posecast-db compare --json a.pcdb:walk_01 b.pcdb:walk_01\n",
      {{"json", false}, {"worst"}, {"amc-fps"}},
      2,
      2,
      "A and B (motion files, DB:SEQUENCE or builtin:LABEL)"};
  return *kSpec;
}

}  // namespace

int RunCompare(const Args& args, std::ostream& out, std::ostream& err) {
  const CommandSpec& spec = CompareSpec();
  int exit_code = kExitOk;
  std::optional<ParsedFlags> flags = ParseCommandLine(spec, args, {}, out, err, &exit_code);
  if (!flags) return exit_code;
  int worst = 5;
  if (auto v = flags->Value("worst")) {
    std::optional<long long> n = ParseInteger(*v);
    if (!n || *n < 0) return UsageError(spec, "--worst expects a count, got '" + *v + "'", err);
    worst = static_cast<int>(std::min<long long>(*n, 1000000));
  }
  MotionLoadOptions load;
  if (auto v = flags->Value("amc-fps")) {
    std::optional<double> n = ParseNumber(*v);
    if (!n || *n <= 0) {
      return UsageError(spec, "--amc-fps expects a positive number, got '" + *v + "'", err);
    }
    load.amc_fps = *n;
  }
  SkeletonCache skeletons;
  absl::StatusOr<Motion> a = LoadMotionSpec(flags->positional[0], &skeletons, load);
  if (!a.ok()) return Failure(spec, a.status(), err);
  absl::StatusOr<Motion> b = LoadMotionSpec(flags->positional[1], &skeletons, load);
  if (!b.ok()) return Failure(spec, b.status(), err);
  absl::StatusOr<MotionComparison> c = CompareMotions(*a, *b);
  if (!c.ok()) return Failure(spec, c.status(), err);

  std::vector<DofError> sorted = c->dof_errors;
  std::stable_sort(sorted.begin(), sorted.end(), [](const DofError& x, const DofError& y) {
    return x.mean_abs_deg > y.mean_abs_deg;
  });
  if (flags->Has("json")) {
    nlohmann::ordered_json j;
    j["a"] = flags->positional[0];
    j["b"] = flags->positional[1];
    j["frames"] = c->frames_compared;
    j["matched_points"] = c->matched_points;
    j["mean_position_mm"] = c->mean_position_mm;
    j["max_position_mm"] = c->max_position_mm;
    j["per_frame_position_mm"] = c->per_frame_position_mm;
    j["mean_angle_deg"] = c->mean_angle_deg;
    nlohmann::ordered_json dofs = nlohmann::ordered_json::array();
    for (const DofError& d : c->dof_errors) {
      dofs.push_back(
          {{"name", d.name}, {"mean_abs_deg", d.mean_abs_deg}, {"max_abs_deg", d.max_abs_deg}});
    }
    j["dofs"] = dofs;
    out << j.dump(2) << "\n";
    return kExitOk;
  }
  out << absl::StrFormat("frames compared:      %d\n", c->frames_compared)
      << absl::StrFormat("joint position error: mean %.3f mm, max %.3f mm (%d points)\n",
                         c->mean_position_mm, c->max_position_mm, c->matched_points.size())
      << absl::StrFormat("angle error:          mean %.4f deg (%d rotation DOFs)\n",
                         c->mean_angle_deg, c->dof_errors.size());
  if (worst > 0 && !sorted.empty()) {
    out << "worst DOFs (mean / max deg):\n";
    for (int i = 0; i < worst && i < static_cast<int>(sorted.size()); ++i) {
      out << absl::StrFormat("  %-20s %9.4f %9.4f\n", sorted[i].name, sorted[i].mean_abs_deg,
                             sorted[i].max_abs_deg);
    }
  }
  return kExitOk;
}

}  // namespace posecast::dbtools
