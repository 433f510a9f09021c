// Renders a pose as a stick figure (bones as lines between joint origins and to end sites) into
// a PNG with cairo, for posecast-sub --png. Front view: world X to the right, Y up; the figure
// is scaled to fit with a margin, keeping the aspect ratio.
#ifndef POSECAST_CLIENT_SRC_STICK_FIGURE_H_
#define POSECAST_CLIENT_SRC_STICK_FIGURE_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/skeleton.h"

namespace posecast::client {

struct StickFigureOptions {
  int width = 480;
  int height = 640;
  double margin = 0.08;  // fraction of the image kept free on each side
  std::string caption;   // drawn at the top left, e.g. actor and sequence
};

// Image coordinates (pixels, y down) of every joint origin then every end site.
std::vector<Eigen::Vector2d> ProjectStickFigure(const Skeleton& skeleton, const GlobalPose& pose,
                                                const StickFigureOptions& options);

// Fails when the options are out of range, `pose` was not sized for `skeleton`, or the file
// cannot be written (the message names the file).
absl::Status RenderStickFigurePng(const Skeleton& skeleton, const GlobalPose& pose,
                                  const std::string& path, const StickFigureOptions& options = {});

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_SRC_STICK_FIGURE_H_
