// The constants of the motion database file format v1 (docs/database-format.md is the
// normative description) and its checksum, XXH64 computed with the checksum field read as zero.
#ifndef POSECAST_CORE_DATABASE_FORMAT_H_
#define POSECAST_CORE_DATABASE_FORMAT_H_

#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace posecast::pcdb {

static_assert(std::endian::native == std::endian::little,
              "the database file is little-endian and mapped as is; port the reader first");

inline constexpr std::string_view kDbMagic("PCDB\r\n\x1a\n", 8);

// Header field offsets (all little-endian).
inline constexpr size_t kHeaderSize = 128;
inline constexpr size_t kOffMagic = 0;
inline constexpr size_t kOffVersion = 8;
inline constexpr size_t kOffHeaderSize = 12;
inline constexpr size_t kOffFlags = 16;
inline constexpr size_t kOffNumDofs = 20;
inline constexpr size_t kOffNumFrames = 24;
inline constexpr size_t kOffNumSequences = 32;
inline constexpr size_t kOffNumSkeletons = 36;
inline constexpr size_t kOffStringsOffset = 40;  // then size at +8
inline constexpr size_t kOffSkeletonsOffset = 56;
inline constexpr size_t kOffSequencesOffset = 72;
inline constexpr size_t kOffPosesOffset = 88;
inline constexpr size_t kOffFileSize = 104;
inline constexpr size_t kOffReserved = 112;
inline constexpr size_t kOffChecksum = 120;

// Record sizes.
inline constexpr size_t kSkeletonRecordSize = 32;
inline constexpr size_t kJointRecordSize = 136;
inline constexpr size_t kDofRecordSize = 24;
inline constexpr size_t kEndSiteRecordSize = 40;
inline constexpr size_t kSequenceRecordSize = 64;

inline constexpr size_t kSectionAlignment = 8;
inline constexpr size_t kPosesAlignment = 64;

inline constexpr uint64_t AlignUp(uint64_t value, uint64_t alignment) {
  return (value + alignment - 1) / alignment * alignment;
}

// Streaming XXH64 (Collet's xxHash, 64-bit variant): four lanes consume 32-byte stripes, 8 bytes
// per lane per step; the tail and the final avalanche follow the reference exactly, so the value
// equals `xxhsum -H64` of the same bytes.
class Xxh64 {
 public:
  explicit Xxh64(uint64_t seed = 0);
  void Update(const void* data, size_t size);
  uint64_t Digest() const;

 private:
  uint64_t lanes_[4];
  uint64_t total_size_ = 0;
  unsigned char buffer_[32];
  size_t buffered_ = 0;
  uint64_t seed_;
};

inline uint64_t Xxh64Of(std::span<const unsigned char> bytes, uint64_t seed = 0) {
  Xxh64 hash(seed);
  hash.Update(bytes.data(), bytes.size());
  return hash.Digest();
}

// The checksum of a whole file image (at least kHeaderSize bytes): XXH64, seed 0, of the bytes
// with the 8-byte checksum field taken as zero.
uint64_t DatabaseChecksum(std::span<const unsigned char> file);

}  // namespace posecast::pcdb

#endif  // POSECAST_CORE_DATABASE_FORMAT_H_
