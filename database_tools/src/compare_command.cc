// posecast-db compare: joint position and angle errors between two motions.
#include <algorithm>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "command_line.h"
#include "inputs.h"
#include "posecast/core/compare.h"
#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {
int RunCompare(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line(
      "compare",
      "Compares two motions joint by joint (matched by name): mean and max joint position\n"
      "error in millimetres (over the joints and end sites both have) and the mean absolute\n"
      "angle error in degrees per rotation DOF both have. Each of A and B is a motion file\n"
      "(.amc with its ASF found as in 'import', .bvh), DB:SEQUENCE or builtin:LABEL (a\n"
      "procedural default motion: walk, run, boxing, golf, basketball). When frame rates differ,\n"
      "B is resampled to A's rate; frames beyond the shorter motion are not compared.\n",
      "Examples:\n"
      "  posecast-db compare cmu.pcdb:02_01 exported/02_01.bvh\n"
      "  posecast-db compare --json a.pcdb:walk_01 b.pcdb:walk_01\n");
  CLI::App& app = line.app();
  std::string a_spec, b_spec;
  bool json = false;
  long long worst_count = 5;
  MotionLoadOptions load;
  app.add_option("A", a_spec, "motion file, DB:SEQUENCE or builtin:LABEL")
      ->type_name("")
      ->required();
  app.add_option("B", b_spec, "the motion to compare with A, likewise")->type_name("")->required();
  app.add_flag("--json", json, "print JSON (includes the per-frame position error)")
      ->disable_flag_override();
  app.add_option("--worst", worst_count, "how many of the worst DOFs to list in text output")
      ->type_name("N")
      ->transform(Integer("a count", [](long long n) { return n >= 0; }))
      ->capture_default_str();
  app.add_option("--amc-fps", load.amc_fps, "frame rate of AMC files")
      ->type_name("N")
      ->transform(PositiveNumber())
      ->capture_default_str();
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  const int worst = static_cast<int>(std::min<long long>(worst_count, 1000000));
  SkeletonCache skeletons;
  absl::StatusOr<Motion> a = LoadMotionSpec(a_spec, &skeletons, load);
  if (!a.ok()) return line.Failure(a.status(), err);
  absl::StatusOr<Motion> b = LoadMotionSpec(b_spec, &skeletons, load);
  if (!b.ok()) return line.Failure(b.status(), err);
  absl::StatusOr<MotionComparison> c = CompareMotions(*a, *b);
  if (!c.ok()) return line.Failure(c.status(), err);

  std::vector<DofError> sorted = c->dof_errors;
  std::stable_sort(sorted.begin(), sorted.end(), [](const DofError& x, const DofError& y) {
    return x.mean_abs_deg > y.mean_abs_deg;
  });
  if (json) {
    nlohmann::ordered_json j;
    j["a"] = a_spec;
    j["b"] = b_spec;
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
