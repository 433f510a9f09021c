#include "posecast/server/frame_validation.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "posecast/core/str_cat.h"

namespace posecast::server {

bool IsValidActorName(std::string_view name) {
  if (name.empty() || name.size() > kMaxActorNameLength) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
}

v1::RejectReason ValidateSensorFrame(const v1::SensorFrame& in, int64_t capture_ns,
                                     SensorFrame* out, std::string* message) {
  if (!IsValidActorName(in.actor())) {
    *message = StrCat("actor name must be 1-", kMaxActorNameLength,
                      " characters from [A-Za-z0-9_.-], got ", in.actor().size(), " characters");
    return v1::REJECT_REASON_INVALID_ACTOR_NAME;
  }
  if (in.sites_size() != kNumSensorSites) {
    *message = StrCat("expected ", kNumSensorSites, " sites, got ", in.sites_size());
    return v1::REJECT_REASON_WRONG_SITE_COUNT;
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    const v1::SiteReading& r = in.sites(s);
    const bool tracking = r.status() != v1::TRACKER_STATUS_NOT_TRACKING &&
                          r.status() != v1::TRACKER_STATUS_DISCONNECTED;
    const v1::Vec3& p = r.position_m();
    const v1::Quat& q = r.orientation();
    const Eigen::Quaterniond orientation(q.w(), q.x(), q.y(), q.z());
    const ReadingProblem problem =
        AcceptSiteReading(tracking, r.position_valid(), Eigen::Vector3d(p.x(), p.y(), p.z()),
                          r.orientation_valid(), orientation, &out->sites[s]);
    if (problem != ReadingProblem::kNone) {
      *message = DescribeReadingProblem(s, problem, orientation);
      return problem == ReadingProblem::kNonUnitQuaternion ? v1::REJECT_REASON_NON_UNIT_QUATERNION
                                                           : v1::REJECT_REASON_NON_FINITE;
    }
  }
  out->time_s = static_cast<double>(capture_ns) * 1e-9;
  return v1::REJECT_REASON_UNSPECIFIED;
}

}  // namespace posecast::server
