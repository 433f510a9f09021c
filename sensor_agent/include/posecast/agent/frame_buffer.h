// The uplink's bounded frame buffer: a fixed-capacity ring that keeps the newest frames. When it
// is full a push discards the oldest frame and counts it, so a disconnected agent holds at most
// `capacity` frames (the most recent ones) and reports what it dropped instead of buffering
// without bound. Thread-safe (one or more producers, one consumer); storage is allocated once.
#ifndef POSECAST_AGENT_FRAME_BUFFER_H_
#define POSECAST_AGENT_FRAME_BUFFER_H_

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <vector>

#include "posecast/core/tracked_frame.h"

namespace posecast::agent {

struct BufferedFrame {
  uint64_t sequence = 0;
  TrackedFrame frame;
};

class FrameBuffer {
 public:
  explicit FrameBuffer(size_t capacity);  // capacity ≥ 1 (asserted)

  // Adds a frame; when full, the oldest is discarded first. Returns true when one was dropped.
  bool Push(const BufferedFrame& frame);
  // The oldest frame, waiting up to `timeout`; false on timeout or when closed and empty.
  bool Pop(std::chrono::milliseconds timeout, BufferedFrame* out);
  // Wakes a waiting Pop; later Pops return what is left, then false at once.
  void Close();

  size_t size() const;
  size_t capacity() const { return slots_.size(); }
  uint64_t pushed() const;
  uint64_t dropped() const;  // discarded because the buffer was full

 private:
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<BufferedFrame> slots_;
  size_t head_ = 0;  // oldest
  size_t count_ = 0;
  uint64_t pushed_ = 0;
  uint64_t dropped_ = 0;
  bool closed_ = false;
};

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_FRAME_BUFFER_H_
