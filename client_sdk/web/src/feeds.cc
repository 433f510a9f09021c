#include "feeds.h"

#include <algorithm>

#include "pose_codec.h"

namespace posecast::client::web {

StreamQueue::StreamQueue(size_t capacity) : ring_(std::max<size_t>(1, capacity)) {}

void StreamQueue::Offer(const SharedFrame& frame) {
  {
    std::lock_guard lock(mu_);
    if (closed_) return;
    if (size_ == ring_.size()) {
      ring_[head_].reset();
      head_ = (head_ + 1) % ring_.size();
      --size_;
      ++dropped_;
      dropped_total_.fetch_add(1, std::memory_order_relaxed);
    }
    ring_[(head_ + size_) % ring_.size()] = frame;
    ++size_;
  }
  cv_.notify_one();
}

std::optional<StreamQueue::Item> StreamQueue::Pop(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mu_);
  if (!cv_.wait_for(lock, timeout, [&] { return closed_ || size_ > 0; }) || closed_) {
    return std::nullopt;
  }
  Item item{std::move(ring_[head_]), dropped_};
  dropped_ = 0;
  head_ = (head_ + 1) % ring_.size();
  --size_;
  delivered_.fetch_add(1, std::memory_order_relaxed);
  return item;
}

void StreamQueue::Close() {
  {
    std::lock_guard lock(mu_);
    closed_ = true;
  }
  cv_.notify_all();
}

struct Feeds::Feed {
  std::string actor;
  std::unique_ptr<Subscription> subscription;
  std::mutex mu;  // guards queues (the SDK thread reads it for every pose)
  std::vector<std::shared_ptr<StreamQueue>> queues;
  std::atomic<uint64_t> poses{0};
  std::atomic<uint64_t> server_missed{0};
  uint64_t ended_delivered = 0, ended_dropped = 0;  // of streams that left (under mu)

  void OnPose(const Pose& pose) {
    poses.fetch_add(1, std::memory_order_relaxed);
    server_missed.fetch_add(pose.missed, std::memory_order_relaxed);
    auto frame = std::make_shared<const std::string>(Base64(EncodePose(pose, NowUnixNs())));
    std::lock_guard lock(mu);
    for (const std::shared_ptr<StreamQueue>& q : queues) q->Offer(frame);
  }
};

Feeds::Feeds(Client* client, size_t queue_frames) : client_(client), queue_frames_(queue_frames) {}

Feeds::~Feeds() {
  std::map<std::string, std::shared_ptr<Feed>> feeds;
  {
    std::lock_guard lock(mu_);
    feeds.swap(feeds_);
  }
  for (auto& [name, feed] : feeds) {
    if (feed->subscription) feed->subscription->Stop();
    std::lock_guard lock(feed->mu);
    for (auto& q : feed->queues) q->Close();
  }
}

absl::StatusOr<Feeds::Stream> Feeds::Join(const std::string& actor) {
  auto queue = std::make_shared<StreamQueue>(queue_frames_);
  std::lock_guard lock(mu_);
  std::shared_ptr<Feed>& feed = feeds_[actor];
  if (!feed) {
    auto created = std::make_shared<Feed>();
    created->actor = actor;
    SubscribeOptions options;
    options.actor = actor;
    options.global_transforms = true;
    options.server_global_transforms = true;  // and with them the sensor readings
    options.wait_for_actor = true;
    Feed* raw = created.get();
    absl::StatusOr<std::unique_ptr<Subscription>> sub =
        client_->Subscribe(options, [raw](const Pose& pose) { raw->OnPose(pose); });
    if (!sub.ok()) {
      feeds_.erase(actor);
      return sub.status();
    }
    created->subscription = *std::move(sub);
    feed = created;
  }
  {
    std::lock_guard feed_lock(feed->mu);
    feed->queues.push_back(queue);
  }
  total_streams_.fetch_add(1);
  Stream stream;
  stream.queue = queue;
  stream.membership =
      std::shared_ptr<void>(nullptr, [this, actor, queue](void*) { Leave(actor, queue); });
  return stream;
}

void Feeds::Leave(const std::string& actor, const std::shared_ptr<StreamQueue>& queue) {
  queue->Close();
  total_streams_.fetch_sub(1);
  std::shared_ptr<Feed> stop;
  {
    std::lock_guard lock(mu_);
    auto it = feeds_.find(actor);
    if (it == feeds_.end()) return;
    std::shared_ptr<Feed> feed = it->second;
    std::lock_guard feed_lock(feed->mu);
    auto& qs = feed->queues;
    qs.erase(std::remove(qs.begin(), qs.end(), queue), qs.end());
    feed->ended_delivered += queue->delivered();
    feed->ended_dropped += queue->dropped();
    if (qs.empty()) {
      stop = feed;
      feeds_.erase(it);
    }
  }
  // Outside the locks: Stop waits for a running callback, which takes feed->mu.
  if (stop && stop->subscription) stop->subscription->Stop();
}

std::vector<FeedStats> Feeds::Stats() const {
  std::vector<FeedStats> out;
  std::lock_guard lock(mu_);
  for (const auto& [name, feed] : feeds_) {
    FeedStats s;
    s.actor = name;
    s.poses = feed->poses.load();
    s.server_missed = feed->server_missed.load();
    if (feed->subscription) {
      SubscriptionStats sub = feed->subscription->stats();
      s.connected = sub.connected;
      if (!sub.last_error.ok()) s.last_error = std::string(sub.last_error.message());
    }
    std::lock_guard feed_lock(feed->mu);
    s.streams = static_cast<int>(feed->queues.size());
    s.delivered = feed->ended_delivered;
    s.dropped = feed->ended_dropped;
    for (const auto& q : feed->queues) {
      s.delivered += q->delivered();
      s.dropped += q->dropped();
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace posecast::client::web
