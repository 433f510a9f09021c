#include "stats_handler.h"

#include <algorithm>
#include <chrono>

#include "rpc_util.h"

namespace posecast::server {
namespace {

constexpr std::chrono::milliseconds kTickerPeriod{20};

}  // namespace

// ---------------------------------------------------------------------------------------------
// WatchStats: the handler's ticker calls Tick(); a figure is written when the interval is due
// and no write is in flight.
class StatsReactor : public grpc::ServerWriteReactor<v1::ServerStats> {
 public:
  StatsReactor(StatsHandler* service, StreamAccess access, std::chrono::milliseconds interval,
               bool include_actors)
      : service_(service),
        access_(std::move(access)),
        interval_(interval),
        include_actors_(include_actors) {
    previous_ = service_->TakeSnapshot();
    next_due_ = std::chrono::steady_clock::now() + interval_;
  }

  void Tick(std::chrono::steady_clock::time_point now) {
    {
      std::unique_lock lock(mu_);
      if (finishing_ || write_in_flight_ || now < next_due_) return;
      if (grpc::Status allowed = access_.Check(); !allowed.ok()) {
        stop_ = true;
        MaybeFinishLocked(std::move(lock), std::move(allowed));
        return;
      }
      next_due_ = now + interval_;
      write_in_flight_ = true;
      StatsSnapshot snapshot = service_->TakeSnapshot();
      out_.Clear();
      service_->Fill(previous_, snapshot, include_actors_, &out_);
      previous_ = snapshot;
    }
    StartWrite(&out_);
  }

  void Stop() {
    std::unique_lock lock(mu_);
    stop_ = true;
    MaybeFinishLocked(std::move(lock), grpc::Status::OK);
  }

  void OnWriteDone(bool ok) override {
    std::unique_lock lock(mu_);
    write_in_flight_ = false;
    if (!ok) stop_ = true;
    MaybeFinishLocked(std::move(lock), ok ? grpc::Status::OK : grpc::Status::CANCELLED);
  }

  void OnCancel() override {
    std::unique_lock lock(mu_);
    stop_ = true;
    MaybeFinishLocked(std::move(lock), grpc::Status::CANCELLED);
  }

  void OnDone() override {
    service_->Unregister(this);
    delete this;
  }

 private:
  void MaybeFinishLocked(std::unique_lock<std::mutex> lock, grpc::Status status) {
    if (!stop_ || finishing_ || write_in_flight_) return;
    finishing_ = true;
    lock.unlock();
    Finish(status);
  }

  StatsHandler* const service_;
  StreamAccess access_;  // under mu_
  const std::chrono::milliseconds interval_;
  const bool include_actors_;
  std::mutex mu_;
  StatsSnapshot previous_;
  std::chrono::steady_clock::time_point next_due_;
  v1::ServerStats out_;
  bool write_in_flight_ = false;
  bool stop_ = false;
  bool finishing_ = false;
};

// ---------------------------------------------------------------------------------------------

StatsHandler::StatsHandler(Engine* engine, ServiceMetrics* metrics, int64_t start_ns)
    : StatsHandler(Source{.serving = [engine] { return engine->ready(); },
                          .actors =
                              [engine] {
                                std::vector<ActorSnapshot> out;
                                for (const std::shared_ptr<Actor>& actor : engine->Actors()) {
                                  out.push_back(actor->Snapshot());
                                }
                                return out;
                              }},
                   metrics, start_ns) {}

StatsHandler::StatsHandler(Source source, ServiceMetrics* metrics, int64_t start_ns)
    : source_(std::move(source)),
      metrics_(metrics),
      start_ns_(start_ns),
      ticker_([this] { TickerLoop(); }) {}

StatsHandler::~StatsHandler() {
  {
    std::lock_guard lock(ticker_mu_);
    ticker_stop_ = true;
  }
  ticker_cv_.notify_all();
  ticker_.join();
}

void StatsHandler::TickerLoop() {
  std::unique_lock lock(ticker_mu_);
  while (!ticker_stop_) {
    ticker_cv_.wait_for(lock, kTickerPeriod);
    if (ticker_stop_) break;
    lock.unlock();
    {
      std::lock_guard live(live_mu_);
      auto now = std::chrono::steady_clock::now();
      for (StatsReactor* r : watchers_) r->Tick(now);
    }
    lock.lock();
  }
}

void StatsHandler::Unregister(StatsReactor* r) {
  std::lock_guard lock(live_mu_);
  watchers_.erase(r);
}

void StatsHandler::StopWatchers() {
  std::lock_guard lock(live_mu_);
  watchers_stopped_ = true;
  for (StatsReactor* r : watchers_) r->Stop();
}

grpc::ServerWriteReactor<v1::ServerStats>* StatsHandler::WatchStats(
    const v1::WatchStatsRequest& request, StreamAccess access) {
  uint32_t ms = request.interval_ms() == 0 ? 1000 : request.interval_ms();
  ms = std::clamp<uint32_t>(ms, 100, 60000);
  std::lock_guard lock(live_mu_);
  if (watchers_stopped_) return new RefusedWriter<v1::ServerStats>(ShuttingDown());
  auto* reactor = new StatsReactor(this, std::move(access), std::chrono::milliseconds(ms),
                                   request.include_actors());
  watchers_.insert(reactor);
  return reactor;
}

StatsSnapshot StatsHandler::TakeSnapshot() const { return metrics_->Snapshot(NowNs()); }

void StatsHandler::Fill(const StatsSnapshot& previous, const StatsSnapshot& now,
                        bool include_actors, v1::ServerStats* out) const {
  StatsInterval interval;
  interval.previous = previous;
  interval.now = now;
  interval.start_ns = start_ns_;
  interval.serving = source_.serving();
  if (include_actors) interval.actors = source_.actors();
  ToProto(interval, *metrics_, out);
}

}  // namespace posecast::server
