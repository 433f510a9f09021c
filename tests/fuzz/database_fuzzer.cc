// Fuzzes MotionDatabase::FromBytes. Each input is tried twice: as is (exercising the structural
// checks and the checksum), and with its checksum field recomputed, so that mutations reach the
// accessors instead of stopping at the checksum every time.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "posecast/core/database_format.h"
#include "posecast/core/motion_database.h"

namespace {

void Exercise(std::string bytes) {
  absl::StatusOr<posecast::MotionDatabase> db =
      posecast::MotionDatabase::FromBytes(std::move(bytes));
  if (!db.ok()) return;
  volatile float sink = 0.0f;
  for (int64_t f = 0; f < db->num_frames(); ++f) {
    for (float v : db->frame(f)) sink = sink + v;
  }
  for (int s = 0; s < db->num_sequences(); ++s) {
    if (db->FindSequence(db->sequence(s).name) != s) __builtin_trap();
    sink = sink + static_cast<float>(db->sequence_poses(s).size());
  }
  const posecast::Motion motion = db->ExtractMotion(0);
  if (motion.num_frames() != db->sequence(0).num_frames) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string bytes(reinterpret_cast<const char*>(data), size);
  Exercise(bytes);
  if (size >= posecast::pcdb::kHeaderSize) {
    const uint64_t sum = posecast::pcdb::DatabaseChecksum(
        {reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size()});
    std::memcpy(bytes.data() + posecast::pcdb::kOffChecksum, &sum, sizeof(sum));
    Exercise(std::move(bytes));
  }
  return 0;
}
