#include "posecast/agent/is900_replay.h"

#include <array>
#include <vector>

#include "posecast/agent/replay.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {

namespace {

class Is900ReplaySource : public FrameSource {
 public:
  Is900ReplaySource(Recording recording, bool realtime, is900::RecordingDecoder decoder)
      : recording_(std::move(recording)),
        chunks_(&recording_, realtime),
        realtime_(realtime),
        decoder_(std::move(decoder)) {}

  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout, TrackedFrame* frame) override {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    const auto push = [this](const TrackedFrame& f) { Push(f); };
    while (count_ == 0) {
      if (ended_) return ReadResult::kEnd;
      const auto left = std::max(std::chrono::milliseconds(0),
                                 std::chrono::duration_cast<std::chrono::milliseconds>(
                                     deadline - std::chrono::steady_clock::now()));
      std::string_view bytes;
      int64_t arrival_ns = 0;
      const ReadResult r = chunks_.Next(left, &bytes, &arrival_ns);
      if (r == ReadResult::kTimeout) return ReadResult::kTimeout;
      if (r == ReadResult::kEnd) {
        ended_ = true;
        decoder_.Finish(push);
        continue;
      }
      decoder_.Feed(bytes, arrival_ns, push);
      if (count_ == 0 && std::chrono::steady_clock::now() >= deadline) return ReadResult::kTimeout;
    }
    *frame = pending_[head_];
    head_ = (head_ + 1) % pending_.size();
    --count_;
    return ReadResult::kFrame;
  }

  std::string Describe() const override {
    return StrCat("replay of ", recording_.chunks.size(), " raw IS-900 chunks (",
                  recording_.bytes.size(), " bytes)",
                  realtime_ ? " at the recorded pace" : " as fast as possible");
  }

  SourceCounters counters() const override { return decoder_.counters(); }

 private:
  void Push(const TrackedFrame& f) {
    if (count_ == pending_.size()) {  // cannot happen for sane chunk sizes; keep the newest
      head_ = (head_ + 1) % pending_.size();
      --count_;
    }
    pending_[(head_ + count_) % pending_.size()] = f;
    ++count_;
  }

  Recording recording_;
  ReplayChunks chunks_;
  bool realtime_;
  is900::RecordingDecoder decoder_;
  std::array<TrackedFrame, 64> pending_{};
  size_t head_ = 0;
  size_t count_ = 0;
  bool ended_ = false;
};

}  // namespace

absl::StatusOr<std::unique_ptr<FrameSource>> MakeIs900ReplaySource(Recording recording,
                                                                   bool realtime,
                                                                   const std::string& map_path) {
  absl::StatusOr<is900::RecordingDecoder> decoder =
      is900::RecordingDecoder::Create(recording.header, map_path);
  if (!decoder.ok()) return decoder.status();
  return std::unique_ptr<FrameSource>(
      new Is900ReplaySource(std::move(recording), realtime, *std::move(decoder)));
}

}  // namespace posecast::agent
