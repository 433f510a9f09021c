// The compact pose layout the gateway sends browsers (docs/web.md, "Wire layout"): a 64-byte
// header and float32 joint frames and sensor readings, little-endian, base64 in a Server-Sent
// Event. Encoded once per pose and shared by every browser watching the actor.
#ifndef POSECAST_CLIENT_WEB_SRC_POSE_CODEC_H_
#define POSECAST_CLIENT_WEB_SRC_POSE_CODEC_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "posecast/client/client.h"

namespace posecast::client::web {

inline constexpr uint32_t kPoseLayoutVersion = 1;
inline constexpr size_t kPoseHeaderBytes = 64;
inline constexpr size_t kJointFloats = 7;  // x y z qw qx qy qz
inline constexpr size_t kSensorFloats =
    8;  // x y z qw qx qy qz validity (1 position, 2 orientation)

// Header flag bits.
inline constexpr uint32_t kFlagPriorOnly = 1;
inline constexpr uint32_t kFlagColdStart = 2;
inline constexpr uint32_t kFlagRestarted = 4;
inline constexpr uint32_t kFlagSolverConverged = 8;

// The bytes of `pose` (its global_joints and sensors, which the gateway asks the server for)
// received by the gateway at `gateway_received_ns`.
std::string EncodePose(const Pose& pose, int64_t gateway_received_ns);
size_t EncodedPoseBytes(size_t joints, size_t sensors);

std::string Base64(std::string_view bytes);

}  // namespace posecast::client::web

#endif  // POSECAST_CLIENT_WEB_SRC_POSE_CODEC_H_
