// A live tracker source that survives losing its link: a USB-serial adapter pulled and plugged
// back, a serial-to-Ethernet bridge restarted, a tracker power-cycled (it comes back
// unconfigured and silent, so a link that delivers no frame for `idle_limit` counts as lost
// too). When the wrapped source fails, ReopeningSource closes it, delivers no frames (Next
// returns kTimeout, so the agent's loop, its uplink stream and its signals carry on) and opens
// the source again with exponential backoff — which reruns the whole setup — until it works;
// then frames flow again. Every loss, attempt and recovery is logged with the reason, and
// counted with the wrapped source's own counters (summed over every source it opened):
//
//   link_failures       open links that failed (read error, end of stream, idle)
//   link_reopens        links opened again successfully
//   link_open_attempts  attempts to open again (successful or not)
//   link_down_ms        time without a link (from the failure, or the last frame of a link
//                       that fell silent): the sum of the outages, the current one included
//   link_down           1 while the link is down
//
// With `max_backoff` zero a failure is returned as before (fatal: the agent exits 1 and leaves
// recovery to its supervisor). A raw tap given to SetRawTap is handed to every source opened;
// each one's bytes are recorded from the end of its setup, so a recording spans the outage.
// gRPC-free.
#ifndef POSECAST_AGENT_REOPENING_SOURCE_H_
#define POSECAST_AGENT_REOPENING_SOURCE_H_

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "posecast/agent/source.h"

namespace posecast::agent {

struct ReopenOptions {
  std::chrono::milliseconds initial_backoff{250};  // the first attempt after a loss waits this
  std::chrono::milliseconds max_backoff{5000};     // doubling up to this; 0: never reopen
  std::chrono::milliseconds idle_limit{3000};      // no frame this long = lost; 0: never
  std::function<void(const std::string&)> log;     // one line per loss, failed attempt, recovery
};

class ReopeningSource : public FrameSource {
 public:
  using Opener = std::function<absl::StatusOr<std::unique_ptr<FrameSource>>()>;

  // `first` is the source already opened (the agent refuses to start without one); `reopen`
  // opens another like it.
  ReopeningSource(std::unique_ptr<FrameSource> first, Opener reopen, ReopenOptions options);
  ~ReopeningSource() override;

  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout, TrackedFrame* frame) override;
  std::string Describe() const override { return description_; }
  SourceCounters counters() const override;
  bool supports_raw_tap() const override { return raw_tap_; }
  void SetRawTap(RawTap* tap) override;
  std::map<std::string, std::string> RecordingMetadata() const override { return metadata_; }

  bool link_up() const { return inner_ != nullptr; }

 private:
  using Clock = std::chrono::steady_clock;
  // Closes the current source after `why`; the outage counts from `since` (the last frame when
  // the link fell silent); schedules the first attempt.
  void Lose(const std::string& why, Clock::time_point since);
  void Log(const std::string& line) const;
  // Waits up to `timeout` for the next attempt and makes it when due.
  void TryReopen(std::chrono::milliseconds timeout);

  std::unique_ptr<FrameSource> inner_;
  Opener reopen_;
  ReopenOptions options_;
  std::string description_;
  std::map<std::string, std::string> metadata_;
  bool raw_tap_ = false;
  RawTap* tap_ = nullptr;
  SourceCounters retired_;  // the closed sources' counters, summed
  Clock::time_point last_frame_;
  Clock::time_point down_since_;
  Clock::time_point next_attempt_;
  std::chrono::milliseconds backoff_{0};
  Clock::duration down_before_{0};  // finished outages
  uint64_t failures_ = 0;
  uint64_t reopens_ = 0;
  uint64_t attempts_ = 0;
  uint64_t outage_attempts_ = 0;
  std::string last_attempt_error_;
};

// The agent started before its tracker is there (plugged in later, powered on after the PC, a
// bridge still booting; posecast-agent --wait-for-device): tries `open` until it works, with
// the backoff of `options` (the first retry after initial_backoff), logging the first error,
// every new one (and every 12th repeat) and the success. Returns the source, the last error
// when max_backoff is zero (no waiting), or CANCELLED once `stop` is set (checked every 20 ms).
absl::StatusOr<std::unique_ptr<FrameSource>> OpenWhenPresent(const ReopeningSource::Opener& open,
                                                             const ReopenOptions& options,
                                                             const std::atomic<bool>& stop);

// An Opener that calls `open(options)` (e.g. &Is900Source::Open with its options).
template <typename Options, typename Source>
ReopeningSource::Opener MakeOpener(absl::StatusOr<std::unique_ptr<Source>> (*open)(const Options&),
                                   Options options) {
  return [open, options = std::move(options)]() -> absl::StatusOr<std::unique_ptr<FrameSource>> {
    absl::StatusOr<std::unique_ptr<Source>> source = open(options);
    if (!source.ok()) return source.status();
    return std::unique_ptr<FrameSource>(*std::move(source));
  };
}

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_REOPENING_SOURCE_H_
