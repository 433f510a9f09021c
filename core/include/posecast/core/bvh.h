// Biovision BVH motions: HIERARCHY (ROOT/JOINT/End Site, OFFSET, CHANNELS in any order and
// count, 0–6 per joint) and MOTION (Frames, Frame Time, one line of channel values per frame).
//
// Reading: lengths are scaled by `length_to_m` (BVH has no unit; 0.01 for centimetre files, the
// default, which fits Bandai Namco and most CMU conversions). Rotation channels compose in the
// order listed (matrix product order, see rotation.h); position channels replace the offset
// component. Writing an arbitrary skeleton: joint frames are re-expressed with world-aligned
// rest frames (the pre-rotations are folded into the channels), so global joint positions are
// reproduced exactly.
#ifndef POSECAST_CORE_BVH_H_
#define POSECAST_CORE_BVH_H_

#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"

namespace posecast {

inline constexpr double kBvhDefaultLengthToM = 0.01;

// Parses BVH text (LF or CRLF). Errors read "<source>:<line>: <what was expected>".
absl::StatusOr<Motion> ParseBvh(std::string_view text, std::string_view source,
                                double length_to_m = kBvhDefaultLengthToM);
// Reads a file (plain or gzip); the motion's name is the file stem.
absl::StatusOr<Motion> ReadBvh(const std::string& path, double length_to_m = kBvhDefaultLengthToM);

// BVH text for any motion. Lengths are written in 1/length_to_m units (centimetres by default).
// = hierarchy + MotionHeader + every frame of a BvhWriter.
std::string WriteBvh(const Motion& motion, double length_to_m = kBvhDefaultLengthToM);

// Writes BVH a frame at a time, for motion recorded as it happens: the hierarchy once, then
// the MOTION header, then one line per pose. Frames must be appended in order (a re-expressed
// 3-DOF joint keeps the Euler branch nearest the previous frame's).
class BvhWriter {
 public:
  explicit BvhWriter(const Skeleton& skeleton, double length_to_m = kBvhDefaultLengthToM);
  ~BvhWriter();
  BvhWriter(BvhWriter&&) noexcept;
  BvhWriter& operator=(BvhWriter&&) noexcept;

  // "HIERARCHY\n" … the closing brace of the root.
  const std::string& hierarchy() const;
  const Skeleton& skeleton() const;
  // "MOTION\nFrames: N\nFrame Time: T\n".
  static std::string MotionHeader(int frames, double frame_time_s);
  // Appends the channel values of `pose` (the skeleton's DOF vector) as one line.
  void AppendFrame(std::span<const double> pose, std::string* out);

 private:
  struct Plan;
  std::unique_ptr<Plan> plan_;
};

}  // namespace posecast

#endif  // POSECAST_CORE_BVH_H_
