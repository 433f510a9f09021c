// Comparing two motions joint by joint, matched by name: per-frame and mean joint-position error
// (millimetres, over joints and end sites present in both) and per-DOF angle error (degrees,
// wrapped, over rotation DOFs present in both, by DOF name). When frame rates differ, the second
// motion is resampled to the first's rate; frames beyond the shorter motion are not compared.
#ifndef POSECAST_CORE_COMPARE_H_
#define POSECAST_CORE_COMPARE_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"

namespace posecast {

struct DofError {
  std::string name;
  double mean_abs_deg = 0.0;
  double max_abs_deg = 0.0;
};

struct MotionComparison {
  int frames_compared = 0;
  std::vector<std::string> matched_points;    // joint and end-site names used for positions
  std::vector<double> per_frame_position_mm;  // mean over matched points, per frame
  double mean_position_mm = 0.0;
  double max_position_mm = 0.0;
  std::vector<DofError> dof_errors;  // rotation DOFs present in both, by name
  double mean_angle_deg = 0.0;       // mean over dof_errors
};

// Fails when the motions share no joint name or have no frames.
absl::StatusOr<MotionComparison> CompareMotions(const Motion& a, const Motion& b);

}  // namespace posecast

#endif  // POSECAST_CORE_COMPARE_H_
