#include "posecast/bridge/osc.h"

#include <bit>
#include <cassert>
#include <cstring>

namespace posecast::bridge {
namespace {

// Seconds from the NTP epoch (1900-01-01) to the Unix epoch (1970-01-01).
constexpr uint64_t kNtpToUnixS = 2'208'988'800ull;

}  // namespace

uint64_t OscTimetagFromUnixNs(int64_t unix_ns) {
  const uint64_t ns = unix_ns < 0 ? 0 : static_cast<uint64_t>(unix_ns);
  const uint64_t seconds = ns / 1'000'000'000ull + kNtpToUnixS;
  const uint64_t fraction = ((ns % 1'000'000'000ull) << 32) / 1'000'000'000ull;
  return seconds << 32 | fraction;
}

void OscWriter::Clear() {
  bytes_.clear();
  in_bundle_ = false;
  in_message_ = false;
}

void OscWriter::PutU32(uint32_t v) {
  const uint8_t b[4] = {static_cast<uint8_t>(v >> 24), static_cast<uint8_t>(v >> 16),
                        static_cast<uint8_t>(v >> 8), static_cast<uint8_t>(v)};
  bytes_.insert(bytes_.end(), b, b + 4);
}

void OscWriter::PutString(std::string_view s) {
  assert(s.find('\0') == std::string_view::npos);
  bytes_.insert(bytes_.end(), s.begin(), s.end());
  // The terminating NUL, then NULs up to the next multiple of four.
  const size_t padded = (s.size() / 4 + 1) * 4;
  bytes_.insert(bytes_.end(), padded - s.size(), 0);
}

void OscWriter::BeginBundle(uint64_t timetag) {
  assert(!in_bundle_ && !in_message_);
  in_bundle_ = true;
  PutString("#bundle");
  PutU32(static_cast<uint32_t>(timetag >> 32));
  PutU32(static_cast<uint32_t>(timetag));
}

void OscWriter::EndBundle() {
  assert(in_bundle_ && !in_message_);
  in_bundle_ = false;
}

void OscWriter::BeginMessage(std::string_view address, std::string_view types) {
  assert(!in_message_);
  assert(!address.empty() && address[0] == '/');
  in_message_ = true;
  if (in_bundle_) {
    element_start_ = bytes_.size();
    PutU32(0);  // the element's size, patched by EndMessage()
  }
  PutString(address);
  bytes_.push_back(',');
  bytes_.insert(bytes_.end(), types.begin(), types.end());
  const size_t tags = 1 + types.size();
  bytes_.insert(bytes_.end(), (tags / 4 + 1) * 4 - tags, 0);
  types_ = types;
  next_type_ = 0;
}

void OscWriter::Expect(char type) {
  assert(in_message_ && next_type_ < types_.size() && types_[next_type_] == type);
  (void)type;
  ++next_type_;
}

void OscWriter::Int32(int32_t value) {
  Expect('i');
  PutU32(static_cast<uint32_t>(value));
}

void OscWriter::Float32(float value) {
  Expect('f');
  PutU32(std::bit_cast<uint32_t>(value));
}

void OscWriter::String(std::string_view value) {
  Expect('s');
  PutString(value);
}

void OscWriter::EndMessage() {
  assert(in_message_ && next_type_ == types_.size());
  in_message_ = false;
  if (in_bundle_) {
    const uint32_t size = static_cast<uint32_t>(bytes_.size() - element_start_ - 4);
    bytes_[element_start_] = static_cast<uint8_t>(size >> 24);
    bytes_[element_start_ + 1] = static_cast<uint8_t>(size >> 16);
    bytes_[element_start_ + 2] = static_cast<uint8_t>(size >> 8);
    bytes_[element_start_ + 3] = static_cast<uint8_t>(size);
  }
}

}  // namespace posecast::bridge
