// The calibration prior of the embedded default database (server/data/README.md): the
// eigen-skeleton of the CMU subjects, compiled in from server/data/cmu_skeleton_model.skm.
#ifndef POSECAST_SERVER_SRC_DEFAULT_SKELETON_MODEL_H_
#define POSECAST_SERVER_SRC_DEFAULT_SKELETON_MODEL_H_

#include <string_view>

namespace posecast::server {

// The model file's text (JSON, synth::SkeletonModel::Parse reads it).
std::string_view DefaultSkeletonModelText();

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_DEFAULT_SKELETON_MODEL_H_
