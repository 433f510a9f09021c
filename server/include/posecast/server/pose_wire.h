// Fan-out encoding of a PoseFrame. Everything an actor's subscribers share (DOF values, root,
// status, stage timestamps up to solved_ns, the optional global transforms) is serialised once
// per pose; each subscriber's write appends only its own fields — sent_ns, missed since its
// previous pose, and its running totals — as a second, short serialised PoseFrame. Protobuf
// parses a concatenation of serialised messages as their merge (a later scalar replaces, a
// repeated field appends, a submessage merges), so every client parses exactly the PoseFrame it
// would have received serialised whole; the wire contract and the SDK are unchanged. The shared
// part must leave these per-subscriber fields unset. No gRPC here (protobuf wire format only).
#ifndef POSECAST_SERVER_POSE_WIRE_H_
#define POSECAST_SERVER_POSE_WIRE_H_

#include <cstddef>
#include <cstdint>

namespace posecast::server {

// One subscriber's fields of one PoseFrame.
struct SubscriberFields {
  int64_t sent_ns = 0;  // PoseFrame.timestamps.sent_ns
  uint64_t missed = 0;  // PoseFrame.missed
  uint64_t delivered_total = 0;
  uint64_t missed_total = 0;
};

// Room for the longest suffix: timestamps {sent_ns} (2 + 1 + 10 bytes) and three 11-byte
// varint fields.
inline constexpr size_t kMaxSubscriberSuffixBytes = 48;

// Serialises `fields` as a PoseFrame holding only them (zero fields omitted, as proto3 does) into
// `out`, which has room for kMaxSubscriberSuffixBytes, and returns the length. No allocation.
size_t EncodeSubscriberSuffix(const SubscriberFields& fields, uint8_t* out);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_POSE_WIRE_H_
