#include "posecast/agent/replay.h"

#include <thread>

#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace {
int64_t NowUnixNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}
}  // namespace

ReplayClock::ReplayClock(bool realtime) : realtime_(realtime) {}

void ReplayClock::Start(int64_t t_ns) {
  if (started_) return;
  started_ = true;
  t0_ns_ = t_ns;
  start_unix_ns_ = NowUnixNs();
  start_steady_ = std::chrono::steady_clock::now();
}

bool ReplayClock::WaitUntilDue(int64_t t_ns, std::chrono::milliseconds timeout) {
  Start(t_ns);
  if (!realtime_) return true;
  const auto due = start_steady_ + std::chrono::nanoseconds(t_ns - t0_ns_);
  if (due > std::chrono::steady_clock::now() + timeout) {
    std::this_thread::sleep_for(timeout);
    return false;
  }
  std::this_thread::sleep_until(due);
  return true;
}

int64_t ReplayClock::UnixNs(int64_t t_ns) {
  Start(t_ns);
  return start_unix_ns_ + (t_ns - t0_ns_);
}

absl::StatusOr<std::unique_ptr<ReplayFrameSource>> ReplayFrameSource::Create(Recording recording,
                                                                             bool realtime) {
  if (recording.header.kind != RecordingKind::kFrames) {
    return absl::InvalidArgumentError(
        "replay: this recording holds raw tracker bytes; it replays through the source that made "
        "it (metadata source=" +
        (recording.header.metadata.count("source") ? recording.header.metadata.at("source")
                                                   : std::string("?")) +
        ")");
  }
  return std::unique_ptr<ReplayFrameSource>(new ReplayFrameSource(std::move(recording), realtime));
}

absl::StatusOr<ReadResult> ReplayFrameSource::Next(std::chrono::milliseconds timeout,
                                                   TrackedFrame* frame) {
  if (next_ == recording_.frames.size()) return ReadResult::kEnd;
  const RecordedFrame& f = recording_.frames[next_];
  if (!clock_.WaitUntilDue(f.t_ns, timeout)) return ReadResult::kTimeout;
  *frame = f.frame;
  if (f.frame.t_capture_ns != 0) {
    frame->t_capture_ns = clock_.UnixNs(f.frame.t_capture_ns - recording_.header.start_unix_ns);
  }
  ++next_;
  return ReadResult::kFrame;
}

std::string ReplayFrameSource::Describe() const {
  const auto& meta = recording_.header.metadata;
  const auto it = meta.find("source");
  return StrCat("replay of ", recording_.frames.size(), " frames",
                it != meta.end() ? StrCat(" recorded from ", it->second) : std::string(),
                clock_.realtime() ? " at the recorded pace" : " as fast as possible");
}

ReplayChunks::ReplayChunks(const Recording* recording, bool realtime)
    : recording_(recording), clock_(realtime) {}

ReadResult ReplayChunks::Next(std::chrono::milliseconds timeout, std::string_view* bytes,
                              int64_t* arrival_unix_ns) {
  if (next_ == recording_->chunks.size()) return ReadResult::kEnd;
  const RecordedChunk& c = recording_->chunks[next_];
  if (!clock_.WaitUntilDue(c.t_ns, timeout)) return ReadResult::kTimeout;
  *bytes = recording_->chunk_bytes(c);
  *arrival_unix_ns = clock_.UnixNs(c.t_ns);
  ++next_;
  return ReadResult::kFrame;
}

}  // namespace posecast::agent
