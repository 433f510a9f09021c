// The bounded uplink buffer keeps the newest frames and counts what it dropped.
#include <gtest/gtest.h>

#include <thread>

#include "posecast/agent/frame_buffer.h"

namespace posecast::agent {
namespace {

using std::chrono::milliseconds;

BufferedFrame Numbered(uint64_t n) {
  BufferedFrame f;
  f.sequence = n;
  f.frame.t_capture_ns = static_cast<int64_t>(n);
  return f;
}

TEST(FrameBufferTest, KeepsTheNewestAndCountsDrops) {
  FrameBuffer buffer(4);
  int dropped = 0;
  for (uint64_t n = 1; n <= 10; ++n) dropped += buffer.Push(Numbered(n)) ? 1 : 0;
  EXPECT_EQ(dropped, 6);
  EXPECT_EQ(buffer.dropped(), 6u);
  EXPECT_EQ(buffer.pushed(), 10u);
  EXPECT_EQ(buffer.size(), 4u);
  BufferedFrame out;
  for (uint64_t n = 7; n <= 10; ++n) {
    ASSERT_TRUE(buffer.Pop(milliseconds(0), &out));
    EXPECT_EQ(out.sequence, n);
    EXPECT_EQ(out.frame.t_capture_ns, static_cast<int64_t>(n));
  }
  EXPECT_FALSE(buffer.Pop(milliseconds(1), &out));
  EXPECT_EQ(buffer.size(), 0u);
}

TEST(FrameBufferTest, NeverHoldsMoreThanItsCapacity) {
  FrameBuffer buffer(3);
  BufferedFrame out;
  uint64_t next_pop = 0;
  for (uint64_t n = 1; n <= 100; ++n) {
    buffer.Push(Numbered(n));
    EXPECT_LE(buffer.size(), 3u);
    if (n % 7 == 0) {
      ASSERT_TRUE(buffer.Pop(milliseconds(0), &out));
      EXPECT_GT(out.sequence, next_pop);  // order is kept across drops
      next_pop = out.sequence;
    }
  }
  EXPECT_EQ(buffer.pushed() - buffer.dropped() - 100 / 7, buffer.size());
}

TEST(FrameBufferTest, PopWaitsForAPushAndCloseWakesIt) {
  FrameBuffer buffer(2);
  std::thread producer([&] {
    std::this_thread::sleep_for(milliseconds(20));
    buffer.Push(Numbered(5));
  });
  BufferedFrame out;
  ASSERT_TRUE(buffer.Pop(milliseconds(5000), &out));
  EXPECT_EQ(out.sequence, 5u);
  producer.join();
  std::thread closer([&] {
    std::this_thread::sleep_for(milliseconds(20));
    buffer.Close();
  });
  EXPECT_FALSE(buffer.Pop(milliseconds(5000), &out));
  closer.join();
}

}  // namespace
}  // namespace posecast::agent
