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
    std::string_view site = SensorSiteName(static_cast<SensorSite>(s));
    SiteReading& o = out->sites[s];
    bool tracking = r.status() != v1::TRACKER_STATUS_NOT_TRACKING &&
                    r.status() != v1::TRACKER_STATUS_DISCONNECTED;
    o.position_valid = tracking && r.position_valid();
    o.orientation_valid = tracking && r.orientation_valid();
    if (o.position_valid) {
      const v1::Vec3& p = r.position_m();
      if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z())) {
        *message = StrCat("site ", s, " (", site, "): position is not finite");
        return v1::REJECT_REASON_NON_FINITE;
      }
      o.position_m = Eigen::Vector3d(p.x(), p.y(), p.z());
    } else {
      o.position_m.setZero();
    }
    if (o.orientation_valid) {
      const v1::Quat& q = r.orientation();
      if (!std::isfinite(q.w()) || !std::isfinite(q.x()) || !std::isfinite(q.y()) ||
          !std::isfinite(q.z())) {
        *message = StrCat("site ", s, " (", site, "): orientation is not finite");
        return v1::REJECT_REASON_NON_FINITE;
      }
      Eigen::Quaterniond quat(q.w(), q.x(), q.y(), q.z());
      double norm = quat.norm();
      if (std::abs(norm - 1.0) > kUnitQuaternionTolerance) {
        *message = StrCat("site ", s, " (", site, "): orientation |q| = ", norm,
                          ", expected 1 within ", kUnitQuaternionTolerance);
        return v1::REJECT_REASON_NON_UNIT_QUATERNION;
      }
      o.orientation = quat.normalized();
    } else {
      o.orientation = Eigen::Quaterniond::Identity();
    }
  }
  out->time_s = static_cast<double>(capture_ns) * 1e-9;
  return v1::REJECT_REASON_UNSPECIFIED;
}

}  // namespace posecast::server
