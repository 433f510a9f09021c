#include "posecast/core/database_format.h"

#include <algorithm>
#include <cassert>
#include <cstring>

namespace posecast::pcdb {
namespace {

constexpr uint64_t kP1 = 0x9E3779B185EBCA87ULL;
constexpr uint64_t kP2 = 0xC2B2AE3D27D4EB4FULL;
constexpr uint64_t kP3 = 0x165667B19E3779F9ULL;
constexpr uint64_t kP4 = 0x85EBCA77C2B2AE63ULL;
constexpr uint64_t kP5 = 0x27D4EB2F165667C5ULL;

inline uint64_t Load64(const unsigned char* p) {
  uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}
inline uint32_t Load32(const unsigned char* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}
inline uint64_t Round(uint64_t acc, uint64_t input) {
  acc += input * kP2;
  acc = std::rotl(acc, 31);
  return acc * kP1;
}
inline uint64_t MergeRound(uint64_t acc, uint64_t lane) {
  acc ^= Round(0, lane);
  return acc * kP1 + kP4;
}

}  // namespace

Xxh64::Xxh64(uint64_t seed) : seed_(seed) {
  lanes_[0] = seed + kP1 + kP2;
  lanes_[1] = seed + kP2;
  lanes_[2] = seed;
  lanes_[3] = seed - kP1;
}

void Xxh64::Update(const void* data, size_t size) {
  const auto* p = static_cast<const unsigned char*>(data);
  total_size_ += size;
  if (buffered_ > 0) {
    const size_t take = std::min(size, 32 - buffered_);
    std::memcpy(buffer_ + buffered_, p, take);
    buffered_ += take;
    p += take;
    size -= take;
    if (buffered_ < 32) return;
    for (int lane = 0; lane < 4; ++lane) {
      lanes_[lane] = Round(lanes_[lane], Load64(buffer_ + 8 * lane));
    }
    buffered_ = 0;
  }
  // Locals keep the four lanes in registers for the long run of stripes.
  uint64_t v0 = lanes_[0], v1 = lanes_[1], v2 = lanes_[2], v3 = lanes_[3];
  while (size >= 32) {
    v0 = Round(v0, Load64(p));
    v1 = Round(v1, Load64(p + 8));
    v2 = Round(v2, Load64(p + 16));
    v3 = Round(v3, Load64(p + 24));
    p += 32;
    size -= 32;
  }
  lanes_[0] = v0;
  lanes_[1] = v1;
  lanes_[2] = v2;
  lanes_[3] = v3;
  if (size > 0) {
    std::memcpy(buffer_, p, size);
    buffered_ = size;
  }
}

uint64_t Xxh64::Digest() const {
  uint64_t h;
  if (total_size_ >= 32) {
    h = std::rotl(lanes_[0], 1) + std::rotl(lanes_[1], 7) + std::rotl(lanes_[2], 12) +
        std::rotl(lanes_[3], 18);
    for (int lane = 0; lane < 4; ++lane) h = MergeRound(h, lanes_[lane]);
  } else {
    h = seed_ + kP5;
  }
  h += total_size_;
  const unsigned char* p = buffer_;
  size_t size = buffered_;
  while (size >= 8) {
    h ^= Round(0, Load64(p));
    h = std::rotl(h, 27) * kP1 + kP4;
    p += 8;
    size -= 8;
  }
  if (size >= 4) {
    h ^= static_cast<uint64_t>(Load32(p)) * kP1;
    h = std::rotl(h, 23) * kP2 + kP3;
    p += 4;
    size -= 4;
  }
  while (size > 0) {
    h ^= (*p) * kP5;
    h = std::rotl(h, 11) * kP1;
    ++p;
    --size;
  }
  h ^= h >> 33;
  h *= kP2;
  h ^= h >> 29;
  h *= kP3;
  h ^= h >> 32;
  return h;
}

uint64_t DatabaseChecksum(std::span<const unsigned char> file) {
  assert(file.size() >= kHeaderSize);
  unsigned char header[kHeaderSize];
  std::memcpy(header, file.data(), kHeaderSize);
  std::memset(header + kOffChecksum, 0, 8);
  Xxh64 hash;
  hash.Update(header, kHeaderSize);
  hash.Update(file.data() + kHeaderSize, file.size() - kHeaderSize);
  return hash.Digest();
}

}  // namespace posecast::pcdb
