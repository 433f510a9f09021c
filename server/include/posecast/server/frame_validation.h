// Actor names as the service accepts them (docs/service.md, "Rejects"). The rest of an incoming
// SensorFrame is checked by its converter, FromProto (posecast/server/wire_convert.h); sequence
// and actor-existence checks happen at the actor.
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

}  // namespace posecast::server

#endif  // POSECAST_SERVER_FRAME_VALIDATION_H_
