#include "posecast/agent/reopening_source.h"

#include <algorithm>
#include <thread>

#include "absl/strings/str_format.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace {

// A failed attempt is logged when its error is new, and then every this many attempts.
constexpr uint64_t kRepeatLogEvery = 12;

std::string SecondsText(std::chrono::steady_clock::duration d) {
  return absl::StrFormat("%.1f s", std::chrono::duration<double>(d).count());
}

}  // namespace

ReopeningSource::ReopeningSource(std::unique_ptr<FrameSource> first, Opener reopen,
                                 ReopenOptions options)
    : inner_(std::move(first)),
      reopen_(std::move(reopen)),
      options_(std::move(options)),
      description_(inner_->Describe()),
      metadata_(inner_->RecordingMetadata()),
      raw_tap_(inner_->supports_raw_tap()),
      last_frame_(Clock::now()) {}

ReopeningSource::~ReopeningSource() = default;

void ReopeningSource::Log(const std::string& line) const {
  if (options_.log) options_.log(StrCat(description_, ": ", line));
}

void ReopeningSource::SetRawTap(RawTap* tap) {
  tap_ = tap;
  if (inner_ != nullptr) inner_->SetRawTap(tap);
}

absl::StatusOr<ReadResult> ReopeningSource::Next(std::chrono::milliseconds timeout,
                                                 TrackedFrame* frame) {
  if (inner_ == nullptr) {
    TryReopen(timeout);
    return ReadResult::kTimeout;
  }
  const bool reopen = options_.max_backoff.count() > 0;
  absl::StatusOr<ReadResult> result = inner_->Next(timeout, frame);
  if (!result.ok()) {
    if (!reopen) return result;
    Lose(StrCat("link lost: ", result.status().message()), Clock::now());
    return ReadResult::kTimeout;
  }
  if (*result == ReadResult::kFrame) {
    last_frame_ = Clock::now();
    return result;
  }
  if (*result == ReadResult::kEnd) {
    if (!reopen) return result;
    Lose("link lost: the stream ended", Clock::now());
    return ReadResult::kTimeout;
  }
  const Clock::duration idle = Clock::now() - last_frame_;
  if (reopen && options_.idle_limit.count() > 0 && idle >= options_.idle_limit) {
    Lose(StrCat("no frame for ", SecondsText(idle),
                " (the tracker stopped sending: powered off or reset?)"),
         last_frame_);
  }
  return ReadResult::kTimeout;
}

void ReopeningSource::Lose(const std::string& why, Clock::time_point since) {
  for (const auto& [name, value] : inner_->counters()) retired_[name] += value;
  inner_->SetRawTap(nullptr);
  inner_.reset();  // closes the link before it is opened again
  ++failures_;
  const Clock::time_point now = Clock::now();
  down_since_ = since;
  backoff_ = std::max(options_.initial_backoff, std::chrono::milliseconds(1));
  next_attempt_ = now + backoff_;
  outage_attempts_ = 0;
  last_attempt_error_.clear();
  Log(StrCat(why, "; opening it again in ", backoff_.count(), " ms"));
}

void ReopeningSource::TryReopen(std::chrono::milliseconds timeout) {
  Clock::time_point now = Clock::now();
  if (now < next_attempt_) {
    std::this_thread::sleep_for(std::min<Clock::duration>(timeout, next_attempt_ - now));
    if (Clock::now() < next_attempt_) return;
  }
  ++attempts_;
  ++outage_attempts_;
  absl::StatusOr<std::unique_ptr<FrameSource>> opened = reopen_();
  now = Clock::now();
  if (opened.ok()) {
    inner_ = *std::move(opened);
    if (tap_ != nullptr) inner_->SetRawTap(tap_);
    down_before_ += now - down_since_;
    last_frame_ = now;
    ++reopens_;
    Log(StrCat("link open again after ", SecondsText(now - down_since_), " (", outage_attempts_,
               outage_attempts_ == 1 ? " attempt)" : " attempts)"));
    return;
  }
  backoff_ = std::min(backoff_ * 2, options_.max_backoff);
  next_attempt_ = now + backoff_;
  std::string error(opened.status().message());
  if (error != last_attempt_error_ || outage_attempts_ % kRepeatLogEvery == 0) {
    Log(StrCat("still down after ", SecondsText(now - down_since_), " (attempt ", outage_attempts_,
               "): ", error, "; next attempt in ", backoff_.count(), " ms"));
  }
  last_attempt_error_ = std::move(error);
}

SourceCounters ReopeningSource::counters() const {
  SourceCounters out = retired_;
  if (inner_ != nullptr) {
    for (const auto& [name, value] : inner_->counters()) out[name] += value;
  }
  Clock::duration down = down_before_;
  if (inner_ == nullptr) down += Clock::now() - down_since_;
  out["link_failures"] = failures_;
  out["link_reopens"] = reopens_;
  out["link_open_attempts"] = attempts_;
  out["link_down_ms"] =
      static_cast<uint64_t>(std::chrono::duration_cast<std::chrono::milliseconds>(down).count());
  out["link_down"] = inner_ == nullptr ? 1 : 0;
  return out;
}

absl::StatusOr<std::unique_ptr<FrameSource>> OpenWhenPresent(const ReopeningSource::Opener& open,
                                                             const ReopenOptions& options,
                                                             const std::atomic<bool>& stop) {
  using Clock = std::chrono::steady_clock;
  const auto log = [&](const std::string& line) {
    if (options.log) options.log(line);
  };
  const Clock::time_point since = Clock::now();
  absl::StatusOr<std::unique_ptr<FrameSource>> opened = open();
  if (opened.ok() || options.max_backoff.count() == 0) return opened;
  std::chrono::milliseconds backoff =
      std::clamp(options.initial_backoff, std::chrono::milliseconds(1), options.max_backoff);
  std::string last_error(opened.status().message());
  log(StrCat("waiting for the tracker: ", last_error, "; next attempt in ", backoff.count(),
             " ms"));
  for (uint64_t attempts = 1;; ++attempts) {
    for (const Clock::time_point due = Clock::now() + backoff; Clock::now() < due;) {
      if (stop.load()) {
        return absl::CancelledError(StrCat("stopped while waiting for the tracker (", attempts,
                                           attempts == 1 ? " attempt" : " attempts", " in ",
                                           SecondsText(Clock::now() - since), "): ", last_error));
      }
      std::this_thread::sleep_for(
          std::min<Clock::duration>(std::chrono::milliseconds(20), due - Clock::now()));
    }
    opened = open();
    if (opened.ok()) {
      log(StrCat("tracker found after ", SecondsText(Clock::now() - since), " (", attempts + 1,
                 " attempts)"));
      return opened;
    }
    backoff = std::min(backoff * 2, options.max_backoff);
    std::string error(opened.status().message());
    if (error != last_error || (attempts + 1) % kRepeatLogEvery == 0) {
      log(StrCat("still waiting for the tracker after ", SecondsText(Clock::now() - since),
                 " (attempt ", attempts + 1, "): ", error, "; next attempt in ", backoff.count(),
                 " ms"));
    }
    last_error = std::move(error);
  }
}

}  // namespace posecast::agent
