// The gateway's fan-out: one SDK subscription per watched actor (server global transforms and
// sensor readings included), each pose encoded once (pose_codec.h) and offered to every browser
// stream watching the actor. A stream has a bounded queue of its own: when it is full the oldest
// frame is dropped and counted, and the count goes to that browser with its next frame; the
// subscription's thread never waits for a browser. The subscription starts with the first
// stream of an actor and stops when the last one leaves.
//
// Threading: Feeds and StreamQueue are thread-safe. Offer runs on the SDK's callback thread;
// Pop on the HTTP thread serving the stream.
#ifndef POSECAST_CLIENT_WEB_SRC_FEEDS_H_
#define POSECAST_CLIENT_WEB_SRC_FEEDS_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/client/client.h"

namespace posecast::client::web {

// An encoded pose as every browser gets it (base64 of the layout), shared.
using SharedFrame = std::shared_ptr<const std::string>;

class StreamQueue {
 public:
  explicit StreamQueue(size_t capacity);
  // Never blocks; a full queue drops its oldest frame (counted).
  void Offer(const SharedFrame& frame);
  struct Item {
    SharedFrame frame;
    uint64_t dropped_before = 0;  // frames dropped since the previous Pop's frame
  };
  // The oldest frame, waiting up to `timeout`; nullopt on timeout or once closed.
  std::optional<Item> Pop(std::chrono::milliseconds timeout);
  void Close();  // wakes Pop for good
  uint64_t delivered() const { return delivered_.load(std::memory_order_relaxed); }
  uint64_t dropped() const { return dropped_total_.load(std::memory_order_relaxed); }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<SharedFrame> ring_;  // fixed size: no allocation per frame
  size_t head_ = 0, size_ = 0;
  uint64_t dropped_ = 0;
  bool closed_ = false;
  std::atomic<uint64_t> delivered_{0};
  std::atomic<uint64_t> dropped_total_{0};
};

struct FeedStats {
  std::string actor;
  int streams = 0;
  uint64_t poses = 0;          // received from the server
  uint64_t server_missed = 0;  // the gateway's own subscription lost them at the server
  uint64_t delivered = 0;      // offered to streams (summed over streams, ended ones too)
  uint64_t dropped = 0;        // dropped from stream queues
  bool connected = false;
  std::string last_error;
};

class Feeds {
 public:
  Feeds(Client* client, size_t queue_frames);
  ~Feeds();  // stops every subscription

  // A stream of `actor`'s poses (starts the actor's subscription when it is the first).
  struct Stream {
    std::shared_ptr<StreamQueue> queue;
    std::shared_ptr<void> membership;  // leaving: destroy it (stops the feed when the last)
  };
  absl::StatusOr<Stream> Join(const std::string& actor);
  std::vector<FeedStats> Stats() const;
  int total_streams() const { return total_streams_.load(); }

 private:
  struct Feed;
  void Leave(const std::string& actor, const std::shared_ptr<StreamQueue>& queue);

  Client* client_;
  size_t queue_frames_;
  mutable std::mutex mu_;
  std::map<std::string, std::shared_ptr<Feed>> feeds_;
  std::atomic<int> total_streams_{0};
};

}  // namespace posecast::client::web

#endif  // POSECAST_CLIENT_WEB_SRC_FEEDS_H_
