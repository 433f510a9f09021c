// Open Sound Control 1.0 encoding (the OSC 1.0 specification, opensoundcontrol.org): messages
// and bundles written into a reusable byte buffer. Every field is big-endian and padded with
// zero bytes to a multiple of 4: an OSC-string is its bytes, a terminating NUL and up to three
// more NULs; the type tag string is ',' followed by one letter per argument (i int32, f float32,
// s string); a bundle is the OSC-string "#bundle", a 64-bit NTP timetag (seconds since
// 1900-01-01 in the high 32 bits, the fraction of a second in the low 32; the value 1 means
// "immediately") and its elements, each an int32 size followed by a message.
//
// The buffer keeps its capacity across Clear(), so a writer reused for every pose allocates
// nothing once it has grown to its steady size. Misuse (an argument that does not match the
// type tags, a message left open) is a programmer error: asserted.
#ifndef POSECAST_BRIDGE_OSC_H_
#define POSECAST_BRIDGE_OSC_H_

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace posecast::bridge {

inline constexpr uint64_t kOscImmediately = 1;

// The NTP timetag of a Unix time (ns since 1970-01-01 UTC).
uint64_t OscTimetagFromUnixNs(int64_t unix_ns);

class OscWriter {
 public:
  OscWriter() = default;

  // Forgets what was written (keeps the memory).
  void Clear();
  // Starts a bundle: the messages until EndBundle() are its elements. Bundles do not nest here.
  void BeginBundle(uint64_t timetag);
  void EndBundle();
  // Starts a message at `address` ("/…") whose arguments have `types` ("sfff…", no comma).
  void BeginMessage(std::string_view address, std::string_view types);
  void Int32(int32_t value);
  void Float32(float value);
  void String(std::string_view value);
  void EndMessage();

  std::span<const uint8_t> bytes() const { return bytes_; }
  size_t size() const { return bytes_.size(); }

 private:
  void PutString(std::string_view s);
  void PutU32(uint32_t v);
  void Expect(char type);

  std::vector<uint8_t> bytes_;
  bool in_bundle_ = false;
  bool in_message_ = false;
  size_t element_start_ = 0;  // offset of the open bundle element's size field
  std::string_view types_;    // the open message's type tags
  size_t next_type_ = 0;
};

}  // namespace posecast::bridge

#endif  // POSECAST_BRIDGE_OSC_H_
