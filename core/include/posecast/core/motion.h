// A motion: a skeleton and a sequence of poses sampled at a fixed rate.
// Poses are frame-major: poses[f * num_dofs + d]. Metres and radians (see skeleton.h).
#ifndef POSECAST_CORE_MOTION_H_
#define POSECAST_CORE_MOTION_H_

#include <span>
#include <string>
#include <vector>

#include "posecast/core/skeleton.h"

namespace posecast {

struct Motion {
  std::string name;
  Skeleton skeleton;
  double fps = 0.0;
  std::vector<double> poses;

  int num_dofs() const { return skeleton.num_dofs(); }
  int num_frames() const {
    return skeleton.num_dofs() == 0 ? 0 : static_cast<int>(poses.size() / skeleton.num_dofs());
  }
  std::span<const double> frame(int f) const {
    return std::span<const double>(poses).subspan(static_cast<size_t>(f) * num_dofs(), num_dofs());
  }
  std::span<double> mutable_frame(int f) {
    return std::span<double>(poses).subspan(static_cast<size_t>(f) * num_dofs(), num_dofs());
  }
};

}  // namespace posecast

#endif  // POSECAST_CORE_MOTION_H_
