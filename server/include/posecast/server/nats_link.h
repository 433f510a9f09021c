// The cluster's one connection to NATS (docs/scale-out.md): core publish/subscribe/request and
// JetStream key-value buckets, over the C client (libnats). Everything NATS-specific of posecast
// is here; the cluster node and the edge speak to NATS only through this class, and nothing
// outside the server component includes it (core/ and synth/ never do).
//
// The connection reconnects by itself, forever, every `reconnect_wait_ms` (subscriptions are
// restored by the client); only the first connect can fail, and then the error says why
// (unreachable, the credentials refused, TLS). Handlers of subscriptions run on the library's
// shared delivery pool (`delivery_threads` threads for the whole process) and must not block.
// Thread-safe.
#ifndef POSECAST_SERVER_NATS_LINK_H_
#define POSECAST_SERVER_NATS_LINK_H_

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

// libnats' handles (nats.h is included by nats_link.cc only).
struct __natsConnection;
struct __natsSubscription;
struct __jsCtx;
struct __kvStore;
struct __natsMsg;

namespace posecast::server {

struct NatsOptions {
  std::vector<std::string> urls;  // nats://host:port (or tls://); at least one
  std::string name;               // the connection's name in the NATS server's monitoring
  // Credentials, at most one kind: user and password (the password read from a file, first
  // line), an nkey seed file ("SU…", nsc's format), or a JWT .creds file.
  std::string user;
  std::string password_file;
  std::string nkey_seed_file;
  std::string creds_file;
  // TLS: a CA file verifies the server (and turns TLS on); a client certificate and key are
  // presented when the NATS server asks for them.
  std::string tls_ca_file;
  std::string tls_cert_file;
  std::string tls_key_file;
  int connect_timeout_ms = 2000;
  int reconnect_wait_ms = 250;
  int delivery_threads = 2;
  // Bytes a disconnected connection buffers for publishing once it is back (then publishes
  // fail and are counted by the caller).
  int reconnect_buffer_bytes = 8 * 1024 * 1024;
};

// Consistency checks without I/O: urls set and of a nats://, tls:// or host:port form, one kind
// of credentials, a user with a password file, cert and key together.
absl::Status ValidateNatsOptions(const NatsOptions& options);

// "a,b" → {"a", "b"} (empty items dropped).
std::vector<std::string> SplitUrls(std::string_view urls);

struct NatsMessage {
  std::string_view subject;
  std::string_view data;
  std::string_view reply;  // empty: no reply wanted
};

class NatsSubscription;
class KvBucket;

class NatsLink {
 public:
  struct Events {
    std::function<void()> disconnected;
    std::function<void()> reconnected;
  };
  // Connects (once, failing with what NATS said: UNAVAILABLE for an unreachable server,
  // UNAUTHENTICATED for refused credentials, FAILED_PRECONDITION for a TLS problem or an
  // unreadable credentials file); the connection then reconnects by itself forever.
  static absl::StatusOr<std::unique_ptr<NatsLink>> Connect(const NatsOptions& options,
                                                           Events events = {});
  ~NatsLink();  // closes: subscriptions end, pending publishes are flushed for up to 1 s
  NatsLink(const NatsLink&) = delete;
  NatsLink& operator=(const NatsLink&) = delete;

  bool connected() const;
  std::string connected_url() const;
  uint64_t reconnects() const { return reconnects_.load(std::memory_order_relaxed); }

  // Core NATS. Publish copies `data` into the connection's buffer and returns at once; it fails
  // (UNAVAILABLE) only when the connection is closed or its reconnect buffer is full.
  absl::Status Publish(std::string_view subject, std::string_view data);
  // An asynchronous subscription; `handler` runs on the delivery pool, one message at a time
  // per subscription. `max_pending` messages wait at most (beyond: the library drops them and
  // the subscription's dropped() counts them).
  using Handler = std::function<void(const NatsMessage& message)>;
  absl::StatusOr<std::unique_ptr<NatsSubscription>> Subscribe(const std::string& subject,
                                                              Handler handler,
                                                              int max_pending = 65536);
  // A request with one reply, or DEADLINE_EXCEEDED / UNAVAILABLE (no responder).
  absl::StatusOr<std::string> Request(const std::string& subject, std::string_view data,
                                      std::chrono::milliseconds timeout);
  // Every reply that arrives within `window` to one request (a scatter-gather over all
  // responders of `subject`), in arrival order; it returns early once `expected` came.
  absl::StatusOr<std::vector<std::string>> RequestAll(const std::string& subject,
                                                      std::string_view data,
                                                      std::chrono::milliseconds window,
                                                      size_t expected = SIZE_MAX);
  absl::Status Flush(std::chrono::milliseconds timeout);

  // A JetStream key-value bucket, created when missing: `ttl` zero keeps values forever,
  // `history` values kept per key (1..64), `replicas` copies in a NATS cluster (1..5). An
  // existing bucket is used as it is.
  absl::StatusOr<std::unique_ptr<KvBucket>> OpenBucket(const std::string& name,
                                                       std::chrono::milliseconds ttl, int history,
                                                       int replicas);

 private:
  NatsLink() = default;
  static void OnDisconnected(__natsConnection* nc, void* closure);
  static void OnReconnected(__natsConnection* nc, void* closure);

  __natsConnection* nc_ = nullptr;
  __jsCtx* js_ = nullptr;
  Events events_;
  std::atomic<uint64_t> reconnects_{0};
  std::atomic<bool> closing_{false};
};

class NatsSubscription {
 public:
  ~NatsSubscription();  // unsubscribes; the handler is not called once this returns
  NatsSubscription(const NatsSubscription&) = delete;
  NatsSubscription& operator=(const NatsSubscription&) = delete;
  // Messages the library dropped because the handler fell `max_pending` behind.
  int64_t dropped() const;

 private:
  friend class NatsLink;
  NatsSubscription() = default;
  static void OnMessage(__natsConnection* nc, __natsSubscription* sub, __natsMsg* msg,
                        void* closure);
  __natsSubscription* sub_ = nullptr;
  NatsLink::Handler handler_;
};

// A JetStream key-value bucket. Every call is a request to the NATS server (~0.2 ms on
// loopback); it fails with UNAVAILABLE while NATS cannot be reached (after `timeout_ms`).
class KvBucket {
 public:
  ~KvBucket();
  KvBucket(const KvBucket&) = delete;
  KvBucket& operator=(const KvBucket&) = delete;

  struct Entry {
    std::string value;
    uint64_t revision = 0;
  };
  // The key's value, or nullopt when it has none (never set, deleted, or expired).
  absl::StatusOr<std::optional<Entry>> Get(const std::string& key) const;
  // Sets the key only if it has no value: its revision, or ALREADY_EXISTS.
  absl::StatusOr<uint64_t> Create(const std::string& key, std::string_view value);
  // Sets the key only if its latest revision is `last`: the new revision, or ABORTED when
  // another write came first (or the value expired).
  absl::StatusOr<uint64_t> Update(const std::string& key, std::string_view value, uint64_t last);
  absl::StatusOr<uint64_t> Put(const std::string& key, std::string_view value);
  absl::Status Delete(const std::string& key);
  // The keys with a value.
  absl::StatusOr<std::vector<std::string>> Keys() const;

  const std::string& name() const { return name_; }

 private:
  friend class NatsLink;
  KvBucket() = default;
  __kvStore* kv_ = nullptr;
  std::string name_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_NATS_LINK_H_
