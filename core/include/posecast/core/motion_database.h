// The motion database: many sequences of poses sharing one skeleton topology, kept in a
// versioned little-endian binary file that is memory-mapped on load (never parsed frame by
// frame). Offline tools build it with MotionDatabaseBuilder; the server only opens it.
//
// Each sequence has a name, a behaviour label, a subject, its own source skeleton (bone lengths
// are per subject; the topology is shared), a frame rate, and its frames stored contiguously as
// float32 values in the shared DOF layout (metres, radians). The file format is documented in
// docs/database-format.md; every version has a golden file under tests/data/golden.
#ifndef POSECAST_CORE_MOTION_DATABASE_H_
#define POSECAST_CORE_MOTION_DATABASE_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/motion.h"
#include "posecast/core/skeleton.h"

namespace posecast {

inline constexpr uint32_t kDatabaseFormatVersion = 1;

struct SequenceInfo {
  std::string name;
  std::string label;       // behaviour, e.g. "walk"; may be empty
  std::string subject;     // e.g. "CMU-02"; may be empty
  std::string source;      // where it was imported from (path), informational
  int skeleton_index = 0;  // into MotionDatabase::skeleton(i)
  double fps = 0.0;
  int64_t first_frame = 0;  // global frame index of its first frame
  int64_t num_frames = 0;
};

class MotionDatabase;

// Editable, in-memory; turns into the file format.
class MotionDatabaseBuilder {
 public:
  // Adds a motion. The first motion fixes the topology; a later one with another topology is
  // refused with a message naming the sequence and the joint that differs. Sequence names must
  // be unique. Identical skeletons (same bone lengths and offsets) are stored once.
  absl::Status Add(const Motion& motion, std::string_view label, std::string_view subject,
                   std::string_view source = {});
  // Adds every sequence of an existing database (for `import --append`).
  absl::Status AddAll(const MotionDatabase& db);

  int num_sequences() const { return static_cast<int>(sequences_.size()); }
  int64_t num_frames() const;

  // The file bytes (format kDatabaseFormatVersion). Fails when empty.
  absl::StatusOr<std::string> Serialize() const;
  absl::Status WriteFile(const std::string& path) const;

 private:
  std::vector<Skeleton> skeletons_;
  std::vector<SequenceInfo> sequences_;
  std::vector<float> poses_;
};

// Read-only view of a database file. Move-only; owns its mapping (or buffer).
class MotionDatabase {
 public:
  // Memory-maps the file and validates header, sections and checksum. Errors name the path and
  // the byte offset of what is wrong.
  static absl::StatusOr<MotionDatabase> Open(const std::string& path);
  // Same checks on bytes in memory (the database takes ownership). `source` names it in errors.
  static absl::StatusOr<MotionDatabase> FromBytes(std::string bytes,
                                                  std::string_view source = "<memory>");

  MotionDatabase(MotionDatabase&&) noexcept;
  MotionDatabase& operator=(MotionDatabase&&) noexcept;
  ~MotionDatabase();

  uint32_t format_version() const;
  int num_dofs() const;
  int64_t num_frames() const;
  int num_sequences() const { return static_cast<int>(sequences_.size()); }
  int num_skeletons() const { return static_cast<int>(skeletons_.size()); }

  // The reference skeleton (the first); every skeleton has its topology.
  const Skeleton& skeleton() const { return skeletons_.front(); }
  const Skeleton& skeleton(int index) const { return skeletons_[index]; }
  const std::vector<std::string>& dof_names() const { return skeleton().dof_names(); }

  const SequenceInfo& sequence(int s) const { return sequences_[s]; }
  const std::vector<SequenceInfo>& sequences() const { return sequences_; }
  std::optional<int> FindSequence(std::string_view name) const;
  const Skeleton& sequence_skeleton(int s) const {
    return skeletons_[sequences_[s].skeleton_index];
  }

  // One pose (num_dofs floats) by global frame index, and all of a sequence's frames.
  std::span<const float> frame(int64_t global_frame) const;
  std::span<const float> sequence_poses(int s) const;
  // All poses, frame-major.
  std::span<const float> all_poses() const;

  // A sequence as a Motion on its own skeleton (values widened to double).
  Motion ExtractMotion(int s) const;

 private:
  struct Storage;
  MotionDatabase() = default;
  static absl::StatusOr<MotionDatabase> FromStorage(std::unique_ptr<Storage> storage,
                                                    std::string_view source);
  std::unique_ptr<Storage> storage_;
  std::vector<Skeleton> skeletons_;
  std::vector<SequenceInfo> sequences_;
};

}  // namespace posecast

#endif  // POSECAST_CORE_MOTION_DATABASE_H_
