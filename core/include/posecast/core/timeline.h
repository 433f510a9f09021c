// Keeps poses received from a stream on the stream's timeline when they are written as a
// uniformly sampled motion (BVH, whose frames are one frame time apart). A frame that never
// reached the writer (superseded before synthesis, rejected, lost in the network, missed by a
// slow subscriber) would otherwise shorten the motion by one frame time, and an hour's take
// would drift away from the video and audio recorded with it. UniformTimeline compares each
// capture interval with the stream's period (the median of the recent intervals) and, where
// whole frames are missing, inserts poses interpolated between its neighbours (Resample's
// interpolation), so that frame i of the output stands at i frame times from the first.
#ifndef POSECAST_CORE_TIMELINE_H_
#define POSECAST_CORE_TIMELINE_H_

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "absl/functional/function_ref.h"
#include "posecast/core/skeleton.h"

namespace posecast {

struct TimelineOptions {
  // A gap up to this long is filled. A longer one (a stream that stopped for a while) is not:
  // the output goes on with the next pose, and the gap is counted in breaks().
  double max_fill_s = 10.0;
};

class UniformTimeline {
 public:
  // Receives the output frames, each a DOF vector of the skeleton.
  using Emit = absl::FunctionRef<void(std::span<const double> frame)>;
  // Intervals before the period is trusted: a gap among the first ones is not recognised.
  static constexpr int kLearnIntervals = 4;
  // The same for an observed capture clock (ObserveCapture), which sees every frame: its period
  // is trusted from two intervals (the larger of the two: a jittery clock is not taken for a
  // fast one), so that a pose a few frames into the stream has its gap recognised.
  static constexpr int kLearnClockIntervals = 2;

  explicit UniformTimeline(Skeleton skeleton, TimelineOptions options = {});

  // Emits the frames that stand for the poses missing before `pose` (captured at `capture_ns`),
  // then `pose` itself; returns the index of `pose`'s frame in the output. A capture time that
  // does not advance is never a gap. `pose` has the skeleton's DOF count. Allocates nothing.
  int64_t Add(int64_t capture_ns, std::span<const double> pose, Emit emit);

  // A capture clock that sees every frame of the stream (a take's accepted sensor frames,
  // superseded ones too): once it is observed, the period comes from its intervals instead of
  // the poses' own, which lose the frames the poses lose — so that the first poses' gaps are
  // recognised as well (a take started before its actor streams begins with a cold synthesiser
  // superseding frames), and sparse poses are not taken for a slower rate. Times that do not
  // advance are ignored. Allocates nothing.
  void ObserveCapture(int64_t capture_ns);

  const Skeleton& skeleton() const { return skeleton_; }
  int64_t poses() const { return poses_; }
  // Frames emitted: poses() + filled().
  int64_t frames() const { return poses_ + filled_; }
  int64_t filled() const { return filled_; }
  int64_t breaks() const { return breaks_; }
  // The time between output frames: capture time elapsed over frame intervals (a break counts
  // as one period), over the intervals checked against a learnt period once there are any (an
  // unchecked gap is not filled, and would otherwise stretch the frame time of a short take
  // that began with a cold synthesiser superseding frames), else over all of them;
  // `fallback_s` before two poses or when no time elapsed.
  double frame_time_s(double fallback_s) const;

 private:
  int64_t Period() const;  // median of the recent intervals (ns); 0 while learning
  void PushInterval(int64_t interval_ns);

  static constexpr int kWindow = 15;
  Skeleton skeleton_;
  int64_t max_fill_ns_;
  std::vector<double> previous_, scratch_;
  std::array<int64_t, kWindow> intervals_{};
  int intervals_seen_ = 0;  // at most kWindow
  int next_interval_ = 0;
  int64_t last_ns_ = 0;
  bool clock_observed_ = false;  // the window holds the observed clock's intervals
  int64_t last_observed_ns_ = 0;
  int64_t poses_ = 0, filled_ = 0, breaks_ = 0;
  int64_t elapsed_ns_ = 0, slots_ = 0;                  // every interval
  int64_t checked_elapsed_ns_ = 0, checked_slots_ = 0;  // those checked against the period
};

}  // namespace posecast

#endif  // POSECAST_CORE_TIMELINE_H_
