#include "posecast/agent/frame_buffer.h"

#include <cassert>

namespace posecast::agent {

FrameBuffer::FrameBuffer(size_t capacity) : slots_(capacity) { assert(capacity >= 1); }

bool FrameBuffer::Push(const BufferedFrame& frame) {
  bool dropped = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++pushed_;
    if (count_ == slots_.size()) {
      head_ = (head_ + 1) % slots_.size();
      --count_;
      ++dropped_;
      dropped = true;
    }
    slots_[(head_ + count_) % slots_.size()] = frame;
    ++count_;
  }
  cv_.notify_one();
  return dropped;
}

bool FrameBuffer::Pop(std::chrono::milliseconds timeout, BufferedFrame* out) {
  std::unique_lock<std::mutex> lock(mu_);
  if (!cv_.wait_for(lock, timeout, [&] { return count_ > 0 || closed_; })) return false;
  if (count_ == 0) return false;
  *out = slots_[head_];
  head_ = (head_ + 1) % slots_.size();
  --count_;
  return true;
}

void FrameBuffer::Close() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
  }
  cv_.notify_all();
}

size_t FrameBuffer::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return count_;
}

uint64_t FrameBuffer::pushed() const {
  std::lock_guard<std::mutex> lock(mu_);
  return pushed_;
}

uint64_t FrameBuffer::dropped() const {
  std::lock_guard<std::mutex> lock(mu_);
  return dropped_;
}

}  // namespace posecast::agent
