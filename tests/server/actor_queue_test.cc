// The actor's input queue: a short burst is synthesised whole, in order; when synthesis falls
// behind the oldest waiting frame gives way (counted) and the newest wins.
#include <gtest/gtest.h>

#include <vector>

#include "posecast/server/actor.h"

namespace posecast::server {
namespace {

PendingFrame FrameWithSequence(uint64_t sequence) {
  PendingFrame frame;
  frame.sequence = sequence;
  frame.received_ns = static_cast<int64_t>(sequence) * 25'000'000;
  return frame;
}

// Takes every waiting frame, as a worker would (one per scheduling round).
std::vector<uint64_t> TakeAll(Actor& actor) {
  std::vector<uint64_t> taken;
  PendingFrame frame;
  while (actor.TakePending(&frame)) {
    taken.push_back(frame.sequence);
    if (!actor.FinishWork()) break;
  }
  return taken;
}

TEST(ActorInputQueue, ABurstWithinTheQueueIsSynthesisedWholeInOrder) {
  Actor actor("a", 0, /*input_queue_frames=*/2);
  Actor::IngestOutcome first = actor.Ingest(FrameWithSequence(1), 7);
  Actor::IngestOutcome second = actor.Ingest(FrameWithSequence(2), 7);
  EXPECT_TRUE(first.schedule);
  EXPECT_FALSE(second.schedule);  // already scheduled: one worker at a time
  EXPECT_FALSE(first.superseded);
  EXPECT_FALSE(second.superseded);
  EXPECT_EQ(actor.frames_waiting(), 2);
  EXPECT_EQ(TakeAll(actor), (std::vector<uint64_t>{1, 2}));
  EXPECT_EQ(actor.frames_dropped(), 0u);
  EXPECT_EQ(actor.frames_waiting(), 0);
}

// The default queue holds what a 40 Hz publisher sends back to back after a 100 ms freeze of the
// whole machine (seen on this VM: both vCPUs stalled 100 ms, the bench then sent four frames at
// once and a two-frame queue superseded two of them).
TEST(ActorInputQueue, TheDefaultQueueAbsorbsTheBurstAfterAHundredMillisecondFreeze) {
  Actor actor("a", 0);
  EXPECT_EQ(actor.input_queue_frames(), Actor::kDefaultInputQueueFrames);
  for (uint64_t s = 1; s <= 4; ++s) EXPECT_FALSE(actor.Ingest(FrameWithSequence(s), 7).superseded);
  EXPECT_EQ(TakeAll(actor), (std::vector<uint64_t>{1, 2, 3, 4}));
  EXPECT_EQ(actor.frames_dropped(), 0u);
}

TEST(ActorInputQueue, WhenFullTheOldestGivesWayAndIsCounted) {
  Actor actor("a", 0, /*input_queue_frames=*/2);
  actor.Ingest(FrameWithSequence(1), 7);
  actor.Ingest(FrameWithSequence(2), 7);
  Actor::IngestOutcome third = actor.Ingest(FrameWithSequence(3), 7);
  EXPECT_TRUE(third.superseded);
  Actor::IngestOutcome fourth = actor.Ingest(FrameWithSequence(4), 7);
  EXPECT_TRUE(fourth.superseded);
  EXPECT_EQ(actor.frames_dropped(), 2u);
  EXPECT_EQ(TakeAll(actor), (std::vector<uint64_t>{3, 4}));  // the newest two survive
}

TEST(ActorInputQueue, AOneFrameQueueKeepsOnlyTheNewest) {
  Actor actor("a", 0, /*input_queue_frames=*/1);
  actor.Ingest(FrameWithSequence(1), 7);
  EXPECT_TRUE(actor.Ingest(FrameWithSequence(2), 7).superseded);
  EXPECT_EQ(actor.frames_dropped(), 1u);
  EXPECT_EQ(TakeAll(actor), (std::vector<uint64_t>{2}));
}

TEST(ActorInputQueue, AFrameArrivingDuringSynthesisKeepsTheActorScheduled) {
  Actor actor("a", 0, 2);
  EXPECT_TRUE(actor.Ingest(FrameWithSequence(1), 7).schedule);
  PendingFrame frame;
  ASSERT_TRUE(actor.TakePending(&frame));
  EXPECT_EQ(frame.sequence, 1u);
  // Arrives while frame 1 is being synthesised: no second scheduling, but FinishWork says stay.
  EXPECT_FALSE(actor.Ingest(FrameWithSequence(2), 7).schedule);
  EXPECT_TRUE(actor.FinishWork());
  ASSERT_TRUE(actor.TakePending(&frame));
  EXPECT_EQ(frame.sequence, 2u);
  EXPECT_FALSE(actor.FinishWork());  // nothing left: unscheduled
  EXPECT_TRUE(actor.Ingest(FrameWithSequence(3), 7).schedule);
}

TEST(ActorInputQueue, RejectedFramesNeverEnterTheQueue) {
  Actor actor("a", 0, 4);
  actor.Ingest(FrameWithSequence(5), 7);
  Actor::IngestOutcome duplicate = actor.Ingest(FrameWithSequence(5), 7);
  Actor::IngestOutcome stale = actor.Ingest(FrameWithSequence(4), 7);
  EXPECT_EQ(duplicate.reason, v1::REJECT_REASON_DUPLICATE_SEQUENCE);
  EXPECT_EQ(duplicate.message, "sequence 5 was already accepted");
  EXPECT_EQ(stale.reason, v1::REJECT_REASON_STALE_SEQUENCE);
  EXPECT_EQ(actor.frames_waiting(), 1);
  // A new stream restarts the sequence.
  EXPECT_EQ(actor.Ingest(FrameWithSequence(1), 8).reason, v1::REJECT_REASON_UNSPECIFIED);
  EXPECT_EQ(TakeAll(actor), (std::vector<uint64_t>{5, 1}));
}

TEST(ActorInputQueue, CapacityIsClampedToTheSupportedRange) {
  EXPECT_EQ(Actor("a", 0, 0).input_queue_frames(), 1);
  EXPECT_EQ(Actor("a", 0, 1000).input_queue_frames(), Actor::kMaxInputQueueFrames);
  EXPECT_EQ(Actor("a", 0, 3).input_queue_frames(), 3);
}

}  // namespace
}  // namespace posecast::server
