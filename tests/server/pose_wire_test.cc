// The fan-out encoding (posecast/server/pose_wire.h): a pose's shared serialisation followed by
// a subscriber's suffix parses as the PoseFrame the subscriber would have received whole.
#include "posecast/server/pose_wire.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/wire_format_lite.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <string>

#include "posecast/v1/posecast.pb.h"

namespace posecast::server {
namespace {

// A pose with every shared field set, as the engine builds it (no per-subscriber fields).
v1::PoseFrame SharedPart() {
  v1::PoseFrame f;
  f.set_actor("alice");
  f.set_sequence(4711);
  for (int i = 0; i < 62; ++i) f.add_dof_values(0.01 * i - 0.3);
  f.mutable_root()->mutable_rotation()->set_w(1.0);
  f.mutable_root()->mutable_translation_m()->set_y(0.95);
  v1::PoseStatus* status = f.mutable_status();
  status->set_sites_valid(5);
  status->set_sites_missing(1);
  status->add_missing_sites(v1::SensorSite(3));
  status->mutable_solver()->set_iterations(7);
  status->set_synth_total_s(6.5e-4);
  v1::StageTimestamps* t = f.mutable_timestamps();
  t->set_capture_ns(1'700'000'000'000'000'000);
  t->set_received_ns(1'700'000'000'000'100'000);
  t->set_dequeued_ns(1'700'000'000'000'200'000);
  t->set_solved_ns(1'700'000'000'000'900'000);
  return f;
}

v1::PoseFrame GlobalsPart() {
  v1::PoseFrame g;
  for (int j = 0; j < 3; ++j) {
    v1::Transform* x = g.add_global_transforms();
    x->mutable_rotation()->set_w(1.0);
    x->mutable_translation_m()->set_x(0.1 * j);
  }
  return g;
}

// A subscriber's fields as the service fills them: the shared part's stamps and its own.
SubscriberFields Fields(int64_t sent_ns, uint64_t missed, uint64_t delivered_total,
                        uint64_t missed_total) {
  const v1::StageTimestamps& t = SharedPart().timestamps();
  return {.stamps = {.capture_ns = t.capture_ns(),
                     .received_ns = t.received_ns(),
                     .dequeued_ns = t.dequeued_ns(),
                     .solved_ns = t.solved_ns(),
                     .sent_ns = sent_ns},
          .missed = missed,
          .delivered_total = delivered_total,
          .missed_total = missed_total};
}

// The whole message the former per-subscriber code built: shared part, globals merged, fields.
v1::PoseFrame Whole(bool globals, const SubscriberFields& s) {
  v1::PoseFrame f = SharedPart();
  if (globals) f.MergeFrom(GlobalsPart());
  f.mutable_timestamps()->set_sent_ns(s.stamps.sent_ns);
  f.set_missed(s.missed);
  f.set_delivered_total(s.delivered_total);
  f.set_missed_total(s.missed_total);
  return f;
}

std::string Suffix(const SubscriberFields& s) {
  uint8_t buf[kMaxSubscriberSuffixBytes];
  const size_t n = EncodeSubscriberSuffix(s, buf);
  EXPECT_LE(n, kMaxSubscriberSuffixBytes);
  return std::string(reinterpret_cast<const char*>(buf), n);
}

void ExpectParsesAsWhole(bool globals, const SubscriberFields& s) {
  std::string wire = SharedPart().SerializeAsString();
  if (globals) wire += GlobalsPart().SerializeAsString();
  wire += Suffix(s);
  v1::PoseFrame parsed;
  ASSERT_TRUE(parsed.ParseFromString(wire));
  const v1::PoseFrame expected = Whole(globals, s);
  EXPECT_EQ(parsed.SerializeAsString(), expected.SerializeAsString())
      << "parsed:\n"
      << parsed.DebugString() << "expected:\n"
      << expected.DebugString();
  EXPECT_EQ(parsed.timestamps().sent_ns(), s.stamps.sent_ns);
  EXPECT_EQ(parsed.timestamps().solved_ns(), SharedPart().timestamps().solved_ns());
  EXPECT_EQ(parsed.missed(), s.missed);
  EXPECT_EQ(parsed.delivered_total(), s.delivered_total);
  EXPECT_EQ(parsed.missed_total(), s.missed_total);
  EXPECT_EQ(parsed.global_transforms_size(), globals ? 3 : 0);
}

TEST(PoseWireTest, SharedPartPlusSuffixParsesAsTheWholeFrame) {
  ExpectParsesAsWhole(false, Fields(1'700'000'000'001'000'000, 0, 1, 0));
  ExpectParsesAsWhole(true, Fields(1'700'000'000'001'000'000, 3, 250, 17));
}

TEST(PoseWireTest, DifferentSubscribersOfOnePoseGetTheirOwnFields) {
  const std::string shared = SharedPart().SerializeAsString();
  v1::PoseFrame a, b;
  ASSERT_TRUE(a.ParseFromString(shared + Suffix(Fields(10, 0, 5, 0))));
  ASSERT_TRUE(b.ParseFromString(shared + Suffix(Fields(20, 2, 3, 9))));
  EXPECT_EQ(a.timestamps().sent_ns(), 10);
  EXPECT_EQ(a.missed(), 0u);
  EXPECT_EQ(a.delivered_total(), 5u);
  EXPECT_EQ(b.timestamps().sent_ns(), 20);
  EXPECT_EQ(b.missed(), 2u);
  EXPECT_EQ(b.missed_total(), 9u);
  EXPECT_EQ(a.sequence(), b.sequence());
  EXPECT_EQ(a.dof_values_size(), 62);
}

// protobufjs (Node's @grpc/proto-loader) decodes a submessage that occurs twice by keeping the
// last occurrence instead of merging: the suffix's timestamps alone must hold every stamp.
TEST(PoseWireTest, TheLastTimestampsOccurrenceHoldsEveryStamp) {
  const std::string wire = SharedPart().SerializeAsString() + GlobalsPart().SerializeAsString() +
                           Suffix(Fields(1'700'000'000'001'000'000, 1, 2, 3));
  google::protobuf::io::CodedInputStream in(reinterpret_cast<const uint8_t*>(wire.data()),
                                            static_cast<int>(wire.size()));
  std::string last;
  int occurrences = 0;
  for (uint32_t tag = in.ReadTag(); tag != 0; tag = in.ReadTag()) {
    if (tag >> 3 == static_cast<uint32_t>(v1::PoseFrame::kTimestampsFieldNumber)) {
      uint32_t length = 0;
      ASSERT_TRUE(in.ReadVarint32(&length));
      ASSERT_TRUE(in.ReadString(&last, static_cast<int>(length)));
      ++occurrences;
      continue;
    }
    ASSERT_TRUE(google::protobuf::internal::WireFormatLite::SkipField(&in, tag));
  }
  EXPECT_EQ(occurrences, 2);
  v1::StageTimestamps replaced;
  ASSERT_TRUE(replaced.ParseFromString(last));
  const v1::StageTimestamps& shared = SharedPart().timestamps();
  EXPECT_EQ(replaced.capture_ns(), shared.capture_ns());
  EXPECT_EQ(replaced.received_ns(), shared.received_ns());
  EXPECT_EQ(replaced.dequeued_ns(), shared.dequeued_ns());
  EXPECT_EQ(replaced.solved_ns(), shared.solved_ns());
  EXPECT_EQ(replaced.sent_ns(), 1'700'000'000'001'000'000);
}

// An edge relays a pose's shared encoding unparsed; DecodeStageStamps gives it the four shared
// stamps to put in each subscriber's suffix, and reads a suffixed frame as a parse merges it.
TEST(PoseWireTest, DecodeStageStampsReadsTheTimestampsWithoutParsingTheRest) {
  StageStamps shared;
  ASSERT_TRUE(DecodeStageStamps(SharedPart().SerializeAsString(), &shared));
  const v1::StageTimestamps& want = SharedPart().timestamps();
  EXPECT_EQ(shared.capture_ns, want.capture_ns());
  EXPECT_EQ(shared.received_ns, want.received_ns());
  EXPECT_EQ(shared.dequeued_ns, want.dequeued_ns());
  EXPECT_EQ(shared.solved_ns, want.solved_ns());
  EXPECT_EQ(shared.sent_ns, 0);

  // Shared part + globals + a suffix whose timestamps override two stamps and add sent_ns.
  std::string wire =
      SharedPart().SerializeAsString() + GlobalsPart().SerializeAsString() +
      Suffix({.stamps = {.solved_ns = 42, .sent_ns = 1'700'000'000'001'000'000}, .missed = 3});
  StageStamps merged;
  ASSERT_TRUE(DecodeStageStamps(wire, &merged));
  v1::PoseFrame parsed;
  ASSERT_TRUE(parsed.ParseFromString(wire));
  EXPECT_EQ(merged.capture_ns, parsed.timestamps().capture_ns());
  EXPECT_EQ(merged.received_ns, parsed.timestamps().received_ns());
  EXPECT_EQ(merged.dequeued_ns, parsed.timestamps().dequeued_ns());
  EXPECT_EQ(merged.solved_ns, 42);
  EXPECT_EQ(merged.sent_ns, parsed.timestamps().sent_ns());

  // No timestamps at all: nothing set, still well-formed. Truncated bytes: refused.
  StageStamps none;
  EXPECT_TRUE(DecodeStageStamps(GlobalsPart().SerializeAsString(), &none));
  EXPECT_EQ(none.capture_ns, 0);
  const std::string whole = SharedPart().SerializeAsString();
  StageStamps cut;
  EXPECT_FALSE(DecodeStageStamps(std::string_view(whole).substr(0, whole.size() - 3), &cut));
}

TEST(PoseWireTest, ZeroFieldsAreOmittedAndExtremesFit) {
  EXPECT_EQ(Suffix({}).size(), 0u);
  // The largest values use every byte of the bound.
  constexpr uint64_t kMax = std::numeric_limits<uint64_t>::max();
  constexpr int64_t kMin = std::numeric_limits<int64_t>::min();
  const SubscriberFields big{.stamps = {kMin, kMin, kMin, kMin, kMin},
                             .missed = kMax,
                             .delivered_total = kMax,
                             .missed_total = kMax};
  EXPECT_EQ(Suffix(big).size(), kMaxSubscriberSuffixBytes);
  EXPECT_EQ(kMaxSubscriberSuffixBytes, 90u);
  v1::PoseFrame parsed;
  ASSERT_TRUE(parsed.ParseFromString(Suffix(big)));
  EXPECT_EQ(parsed.timestamps().capture_ns(), kMin);
  EXPECT_EQ(parsed.timestamps().sent_ns(), kMin);
  EXPECT_EQ(parsed.missed_total(), kMax);
  ExpectParsesAsWhole(false, Fields(-1, 1, 1, 1));
  // A stamp left 0 is omitted, as proto3 omits it.
  EXPECT_EQ(Suffix({.stamps = {.sent_ns = 1}}).size(), 4u);
}

}  // namespace
}  // namespace posecast::server
