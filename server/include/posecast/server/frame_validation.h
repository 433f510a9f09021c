// Checks an incoming SensorFrame (docs/service.md, "Rejects") and converts it to the core
// SensorFrame the synthesiser consumes. Sequence and actor-existence checks happen at the actor.
#ifndef POSECAST_SERVER_FRAME_VALIDATION_H_
#define POSECAST_SERVER_FRAME_VALIDATION_H_

#include <string>
#include <string_view>

#include "posecast/core/sensor_model.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::server {

inline constexpr size_t kMaxActorNameLength = 64;

// 1–64 characters from [A-Za-z0-9_.-].
bool IsValidActorName(std::string_view name);

// Returns REJECT_REASON_UNSPECIFIED and fills *out when the frame is usable; otherwise the reason
// and, in *message, which site and value were wrong. Only components flagged valid are checked
// (invalid ones may hold anything); a site whose tracker status is NOT_TRACKING or DISCONNECTED
// is treated as invalid. Valid orientations are renormalised. out->time_s = capture time in s.
v1::RejectReason ValidateSensorFrame(const v1::SensorFrame& in, int64_t capture_ns,
                                     SensorFrame* out, std::string* message);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_FRAME_VALIDATION_H_
