// What `posecast-db eval` writes: the text table, the JSON report, PNG charts (cairo) and the
// saved reconstructions (AMC on the test skeleton, BVH when it has no ASF data) with the sensor
// signals as CSV, so that anyone can recompute the errors independently.
#ifndef POSECAST_DATABASE_TOOLS_EVAL_OUTPUTS_H_
#define POSECAST_DATABASE_TOOLS_EVAL_OUTPUTS_H_

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "posecast/synth/evaluation.h"

namespace posecast::dbtools {

// The joint-angle table, then one table per motion-quality figure (methods and the truth).
void PrintEvalTable(const synth::EvalReport& report, std::ostream& out);
// The `count` DOFs with the largest overall error of each result, worst first, with their share
// of the total error (mean_deg × rotation DOFs).
void PrintWorstDofs(const synth::EvalReport& report, int count, std::ostream& out);
nlohmann::ordered_json EvalReportJson(const synth::EvalReport& report);
// Writes DIR/error_by_label_<controls>.png (the paper's Fig. 5), one
// DIR/quality_<figure>_<controls>.png per motion-quality figure (every method and the ground
// truth per behaviour) and, for the first test sequence of each label,
// DIR/frames_<sequence>_<controls>.png (Fig. 7). Creates DIR.
absl::Status WriteEvalPlots(const synth::EvalReport& report, const std::string& dir);
// Writes DIR/<method>_<controls>/<sequence>.amc (+ .asf), DIR/truth/<sequence>.amc (+ .asf) and
// DIR/signals/<sequence>.csv. Needs EvalOptions::keep_poses.
absl::Status SaveEvalOutputs(const synth::EvalReport& report,
                             const std::vector<synth::EvalSequence>& tests, const std::string& dir);

}  // namespace posecast::dbtools

#endif  // POSECAST_DATABASE_TOOLS_EVAL_OUTPUTS_H_
