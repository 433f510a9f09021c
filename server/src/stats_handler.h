// WatchStats: a ticker thread (every 20 ms) offers each open stream its next figure, written
// when the stream's interval is due and no write is in flight; figures are made by ToProto
// (StatsInterval) from the service's metrics. Private to the service.
#ifndef POSECAST_SERVER_SRC_STATS_HANDLER_H_
#define POSECAST_SERVER_SRC_STATS_HANDLER_H_

#include <grpcpp/grpcpp.h>

#include <condition_variable>
#include <functional>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "posecast/server/authorizer.h"
#include "posecast/server/engine.h"
#include "posecast/server/metrics.h"
#include "posecast/server/wire_convert.h"
#include "posecast/v1/posecast.grpc.pb.h"

namespace posecast::server {

class StatsReactor;

class StatsHandler {
 public:
  // What the figures say beyond the metrics: serving or not, and the actors' figures.
  struct Source {
    std::function<bool()> serving;
    std::function<std::vector<ActorSnapshot>()> actors;
  };
  // Starts the ticker; `start_ns` is the service's start (uptime). The server's figures are its
  // engine's; the edge's its own source.
  StatsHandler(Engine* engine, ServiceMetrics* metrics, int64_t start_ns);
  StatsHandler(Source source, ServiceMetrics* metrics, int64_t start_ns);
  ~StatsHandler();  // stops and joins the ticker

  // A WatchStats stream every request.interval_ms (0: 1000; clamped to 100–60000);
  // UNAVAILABLE once StopWatchers ran.
  grpc::ServerWriteReactor<v1::ServerStats>* WatchStats(const v1::WatchStatsRequest& request,
                                                        StreamAccess access);
  // Every stream finishes now (OK), and later calls are refused.
  void StopWatchers();

  // For the reactors.
  StatsSnapshot TakeSnapshot() const;
  void Fill(const StatsSnapshot& previous, const StatsSnapshot& now, bool include_actors,
            v1::ServerStats* out) const;
  void Unregister(StatsReactor* r);

 private:
  void TickerLoop();

  const Source source_;
  ServiceMetrics* const metrics_;
  const int64_t start_ns_;

  std::mutex live_mu_;
  std::set<StatsReactor*> watchers_;
  bool watchers_stopped_ = false;

  std::mutex ticker_mu_;
  std::condition_variable ticker_cv_;
  bool ticker_stop_ = false;
  std::thread ticker_;  // last: started once everything above is built
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_STATS_HANDLER_H_
