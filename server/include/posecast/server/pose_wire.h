// Fan-out encoding of a PoseFrame. Everything an actor's subscribers share (DOF values, root,
// status, stage timestamps up to solved_ns, the optional global transforms) is serialised once
// per pose; each subscriber's write appends only its own fields as a second, short serialised
// PoseFrame: the whole StageTimestamps (the shared four stamps again and its own sent_ns), the
// poses it missed since its previous one, and its running totals.
//
// Why the whole StageTimestamps again: runtimes disagree on a submessage that occurs twice.
// C++ and Python merge the occurrences (as the protobuf spec says); protobufjs (Node's
// @grpc/proto-loader) keeps only the last one. A last occurrence holding all five stamps gives
// every runtime the same PoseFrame: merged, the shared stamps are overwritten with equal values;
// replaced, nothing is lost. Scalars (missed, the totals) are last-one-wins everywhere. So every
// client parses exactly the PoseFrame it would have received serialised whole; the wire contract
// and the SDK are unchanged. The shared part must leave missed and the totals unset. No gRPC here
// (protobuf wire format only).
#ifndef POSECAST_SERVER_POSE_WIRE_H_
#define POSECAST_SERVER_POSE_WIRE_H_

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace posecast::server {

// PoseFrame.timestamps (ns since the Unix epoch; 0: unset).
struct StageStamps {
  int64_t capture_ns = 0;
  int64_t received_ns = 0;
  int64_t dequeued_ns = 0;
  int64_t solved_ns = 0;
  int64_t sent_ns = 0;  // this subscriber's write
};

// One subscriber's fields of one PoseFrame.
struct SubscriberFields {
  StageStamps stamps;   // PoseFrame.timestamps, every stamp
  uint64_t missed = 0;  // PoseFrame.missed
  uint64_t delivered_total = 0;
  uint64_t missed_total = 0;
};

// Room for the longest suffix: timestamps (tag, length, five 11-byte varint fields) and three
// 11-byte varint fields.
inline constexpr size_t kMaxSubscriberSuffixBytes = 2 + 5 * 11 + 3 * 11;

// Serialises `fields` as a PoseFrame holding only them (zero fields omitted, as proto3 does) into
// `out`, which has room for kMaxSubscriberSuffixBytes, and returns the length. No allocation.
size_t EncodeSubscriberSuffix(const SubscriberFields& fields, uint8_t* out);

// The StageTimestamps of a serialised PoseFrame (a shared encoding, or one with a suffix: later
// occurrences override earlier ones field by field, as a parse merges them), without parsing the
// rest. An edge of a cluster uses it to give its subscribers every stamp of a pose it relays
// unparsed. False (and *out partly set) when the bytes are not a well-formed PoseFrame's.
// No allocation.
bool DecodeStageStamps(std::string_view pose_frame, StageStamps* out);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_POSE_WIRE_H_
