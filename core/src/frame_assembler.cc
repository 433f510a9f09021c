#include "posecast/core/frame_assembler.h"

namespace posecast {

TrackerStatus ClassifyTrackingStatus(int tracking_status) {
  if (tracking_status <= 0) return TrackerStatus::kNotTracking;
  if (tracking_status < kDegradedTrackingStatus) return TrackerStatus::kDegraded;
  return TrackerStatus::kOk;
}

void ApplyTrackingStatus(int tracking_status, StationSample* sample) {
  sample->status = ClassifyTrackingStatus(tracking_status);
  if (sample->status == TrackerStatus::kNotTracking) sample->reading.position_valid = false;
}

FrameAssembler::FrameAssembler(const StationMap& map) : map_(map) {
  for (SensorSite s : kAllSensorSites) mapped_ += map_.StationOf(s).has_value() ? 1 : 0;
}

void FrameAssembler::Emit(TrackedFrame* out) {
  *out = pending_;
  out->t_capture_ns = first_t_ns_;
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (have_[s]) continue;
    SiteReading& r = out->sites[s];
    r = SiteReading{};
    r.position_valid = false;
    r.orientation_valid = false;
    out->status[s] = TrackerStatus::kDisconnected;
  }
  ++counters_.frames;
  if (have_count_ < mapped_) ++counters_.incomplete_frames;
  have_.fill(false);
  have_count_ = 0;
}

bool FrameAssembler::Add(const StationSample& sample, TrackedFrame* out) {
  ++counters_.samples;
  const std::optional<SensorSite> site = map_.SiteOf(sample.station);
  if (!site) {
    ++counters_.unmapped_samples;
    return false;
  }
  const int s = static_cast<int>(*site);
  bool emitted = false;
  if (have_[s]) {
    Emit(out);
    emitted = true;
  }
  if (have_count_ == 0) first_t_ns_ = sample.t_ns;
  pending_.sites[s] = sample.reading;
  pending_.status[s] = sample.status;
  have_[s] = true;
  ++have_count_;
  if (!emitted && have_count_ == mapped_) {
    Emit(out);
    emitted = true;
  }
  return emitted;
}

bool FrameAssembler::Flush(TrackedFrame* out) {
  if (have_count_ == 0) return false;
  Emit(out);
  return true;
}

}  // namespace posecast
