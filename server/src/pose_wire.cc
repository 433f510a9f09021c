#include "posecast/server/pose_wire.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/wire_format_lite.h>

#include "posecast/v1/posecast.pb.h"

namespace posecast::server {
namespace {

using google::protobuf::io::CodedInputStream;
using google::protobuf::io::CodedOutputStream;

// Wire-format tags (field number << 3 | wire type) of the PoseFrame fields written here; the
// static_asserts tie them to the generated field numbers.
constexpr uint8_t kVarint = 0;
constexpr uint8_t kLengthDelimited = 2;
constexpr uint8_t Tag(int field, uint8_t type) { return static_cast<uint8_t>(field << 3 | type); }
static_assert(v1::PoseFrame::kTimestampsFieldNumber == 7);
static_assert(v1::StageTimestamps::kCaptureNsFieldNumber == 1);
static_assert(v1::StageTimestamps::kReceivedNsFieldNumber == 2);
static_assert(v1::StageTimestamps::kDequeuedNsFieldNumber == 3);
static_assert(v1::StageTimestamps::kSolvedNsFieldNumber == 4);
static_assert(v1::StageTimestamps::kSentNsFieldNumber == 5);
static_assert(v1::PoseFrame::kMissedFieldNumber == 8);
static_assert(v1::PoseFrame::kDeliveredTotalFieldNumber == 9);
static_assert(v1::PoseFrame::kMissedTotalFieldNumber == 10);

uint8_t* PutVarintField(int field, uint64_t value, uint8_t* out) {
  if (value == 0) return out;
  *out++ = Tag(field, kVarint);
  return CodedOutputStream::WriteVarint64ToArray(value, out);
}

}  // namespace

size_t EncodeSubscriberSuffix(const SubscriberFields& fields, uint8_t* out) {
  uint8_t* p = out;
  // int64 fields are varints of the two's-complement value.
  const StageStamps& t = fields.stamps;
  const uint64_t stamps[5] = {static_cast<uint64_t>(t.capture_ns),
                              static_cast<uint64_t>(t.received_ns),
                              static_cast<uint64_t>(t.dequeued_ns),
                              static_cast<uint64_t>(t.solved_ns), static_cast<uint64_t>(t.sent_ns)};
  size_t length = 0;
  for (uint64_t v : stamps) length += v == 0 ? 0 : 1 + CodedOutputStream::VarintSize64(v);
  if (length != 0) {
    // At most 55 bytes: the length is a one-byte varint.
    *p++ = Tag(v1::PoseFrame::kTimestampsFieldNumber, kLengthDelimited);
    *p++ = static_cast<uint8_t>(length);
    for (int k = 0; k < 5; ++k) p = PutVarintField(k + 1, stamps[k], p);
  }
  p = PutVarintField(v1::PoseFrame::kMissedFieldNumber, fields.missed, p);
  p = PutVarintField(v1::PoseFrame::kDeliveredTotalFieldNumber, fields.delivered_total, p);
  p = PutVarintField(v1::PoseFrame::kMissedTotalFieldNumber, fields.missed_total, p);
  return static_cast<size_t>(p - out);
}

bool DecodeStageStamps(std::string_view pose_frame, StageStamps* out) {
  CodedInputStream in(reinterpret_cast<const uint8_t*>(pose_frame.data()),
                      static_cast<int>(pose_frame.size()));
  while (true) {
    const uint32_t tag = in.ReadTag();
    if (tag == 0) return in.ConsumedEntireMessage();  // the end, or a malformed tag
    if (tag != Tag(v1::PoseFrame::kTimestampsFieldNumber, kLengthDelimited)) {
      if (!google::protobuf::internal::WireFormatLite::SkipField(&in, tag)) return false;
      continue;
    }
    uint32_t length = 0;
    if (!in.ReadVarint32(&length)) return false;
    const CodedInputStream::Limit limit = in.PushLimit(static_cast<int>(length));
    while (const uint32_t field_tag = in.ReadTag()) {
      uint64_t value = 0;
      if ((field_tag & 7) != kVarint) {
        if (!google::protobuf::internal::WireFormatLite::SkipField(&in, field_tag)) return false;
        continue;
      }
      if (!in.ReadVarint64(&value)) return false;
      const auto ns = static_cast<int64_t>(value);
      switch (field_tag >> 3) {
        case v1::StageTimestamps::kCaptureNsFieldNumber:
          out->capture_ns = ns;
          break;
        case v1::StageTimestamps::kReceivedNsFieldNumber:
          out->received_ns = ns;
          break;
        case v1::StageTimestamps::kDequeuedNsFieldNumber:
          out->dequeued_ns = ns;
          break;
        case v1::StageTimestamps::kSolvedNsFieldNumber:
          out->solved_ns = ns;
          break;
        case v1::StageTimestamps::kSentNsFieldNumber:
          out->sent_ns = ns;
          break;
        default:
          break;
      }
    }
    if (!in.ConsumedEntireMessage()) return false;
    in.PopLimit(limit);
  }
}

}  // namespace posecast::server
