#include "posecast/server/nats_link.h"

#include <nats/nats.h>

#include <condition_variable>
#include <cstring>
#include <fstream>
#include <mutex>
#include <sstream>

#include "posecast/core/str_cat.h"

namespace posecast::server {
namespace {

std::string LastError(natsStatus s) {
  const char* text = nats_GetLastError(nullptr);
  std::string out = natsStatus_GetText(s);
  if (text != nullptr && *text != '\0' && out != text) out = StrCat(out, " (", text, ")");
  return out;
}

absl::Status Unavailable(std::string_view what, natsStatus s) {
  return absl::UnavailableError(StrCat(what, ": ", LastError(s)));
}

absl::StatusOr<std::vector<std::string>> ReadLines(const std::string& path, std::string_view what) {
  std::ifstream in(path);
  if (!in) return absl::FailedPreconditionError(StrCat(path, ": cannot open the ", what));
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) lines.push_back(line);
  }
  if (lines.empty())
    return absl::FailedPreconditionError(StrCat(path, ": the ", what, " is empty"));
  return lines;
}

// The nkey signature callback: signs the server's nonce with the seed (closure).
natsStatus SignNonce(char** /*custom_error*/, unsigned char** signature, int* length,
                     const char* nonce, void* closure) {
  return nats_Sign(static_cast<const std::string*>(closure)->c_str(), nonce, signature, length);
}

struct Library {
  Library(int threads) {
    nats_Open(-1);
    nats_SetMessageDeliveryPoolSize(threads);
  }
};

}  // namespace

std::vector<std::string> SplitUrls(std::string_view urls) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= urls.size()) {
    size_t comma = urls.find(',', start);
    if (comma == std::string_view::npos) comma = urls.size();
    std::string_view item = urls.substr(start, comma - start);
    while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
    while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
    if (!item.empty()) out.emplace_back(item);
    start = comma + 1;
  }
  return out;
}

absl::Status ValidateNatsOptions(const NatsOptions& o) {
  if (o.urls.empty()) {
    return absl::InvalidArgumentError("--nats: no NATS URL (nats://HOST:PORT[,…])");
  }
  for (const std::string& url : o.urls) {
    const bool scheme = url.starts_with("nats://") || url.starts_with("tls://");
    const bool host_port =
        url.find("://") == std::string::npos && url.rfind(':') != std::string::npos;
    if (!scheme && !host_port) {
      return absl::InvalidArgumentError(
          StrCat("--nats: '", url, "' is not a NATS URL (nats://HOST:PORT or tls://HOST:PORT)"));
    }
  }
  const int kinds = (!o.user.empty() || !o.password_file.empty() ? 1 : 0) +
                    (o.nkey_seed_file.empty() ? 0 : 1) + (o.creds_file.empty() ? 0 : 1);
  if (kinds > 1) {
    return absl::InvalidArgumentError(
        "NATS credentials: give one of --nats-user with --nats-password-file, --nats-nkey-file "
        "or --nats-creds, not several");
  }
  if (o.user.empty() != o.password_file.empty()) {
    return absl::InvalidArgumentError(
        "NATS credentials: --nats-user and --nats-password-file go together");
  }
  if (o.tls_cert_file.empty() != o.tls_key_file.empty()) {
    return absl::InvalidArgumentError(
        "NATS TLS: a client certificate needs both --nats-tls-cert and --nats-tls-key");
  }
  if (o.delivery_threads < 1 || o.delivery_threads > 64) {
    return absl::InvalidArgumentError("NATS: delivery threads must be in [1, 64]");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<NatsLink>> NatsLink::Connect(const NatsOptions& options,
                                                            Events events) {
  if (absl::Status s = ValidateNatsOptions(options); !s.ok()) return s;
  static Library library(options.delivery_threads);
  natsOptions* opts = nullptr;
  if (natsOptions_Create(&opts) != NATS_OK) return absl::InternalError("natsOptions_Create");
  std::unique_ptr<natsOptions, void (*)(natsOptions*)> holder(opts, natsOptions_Destroy);
  std::vector<const char*> servers;
  for (const std::string& url : options.urls) servers.push_back(url.c_str());
  std::string urls;
  for (const std::string& url : options.urls) urls = urls.empty() ? url : StrCat(urls, ",", url);
  natsStatus s = natsOptions_SetServers(opts, servers.data(), static_cast<int>(servers.size()));
  if (s != NATS_OK) return absl::InvalidArgumentError(StrCat("--nats ", urls, ": ", LastError(s)));
  natsOptions_SetNoRandomize(opts, false);
  if (!options.name.empty()) natsOptions_SetName(opts, options.name.c_str());
  natsOptions_SetTimeout(opts, options.connect_timeout_ms);
  natsOptions_SetAllowReconnect(opts, true);
  natsOptions_SetMaxReconnect(opts, -1);
  natsOptions_SetReconnectWait(opts, options.reconnect_wait_ms);
  natsOptions_SetReconnectJitter(opts, 50, 100);
  natsOptions_SetReconnectBufSize(opts, options.reconnect_buffer_bytes);
  natsOptions_SetPingInterval(opts, 2000);
  natsOptions_SetMaxPingsOut(opts, 2);
  natsOptions_UseGlobalMessageDelivery(opts, true);
  natsOptions_SetFailRequestsOnDisconnect(opts, true);

  auto link = std::unique_ptr<NatsLink>(new NatsLink());
  link->events_ = std::move(events);
  natsOptions_SetDisconnectedCB(opts, &NatsLink::OnDisconnected, link.get());
  natsOptions_SetReconnectedCB(opts, &NatsLink::OnReconnected, link.get());

  // Credentials.
  static std::mutex seeds_mu;
  static std::vector<std::unique_ptr<std::string>> seeds;  // the sign callback's closures
  if (!options.user.empty()) {
    absl::StatusOr<std::vector<std::string>> password =
        ReadLines(options.password_file, "NATS password file");
    if (!password.ok()) return password.status();
    natsOptions_SetUserInfo(opts, options.user.c_str(), (*password)[0].c_str());
  } else if (!options.nkey_seed_file.empty()) {
    // nk -gen user -pubout's output: the seed (SU…) and the public key (U…), one a line.
    absl::StatusOr<std::vector<std::string>> lines =
        ReadLines(options.nkey_seed_file, "NATS nkey file");
    if (!lines.ok()) return lines.status();
    std::string seed, public_key;
    for (const std::string& line : *lines) {
      if (line.starts_with("SU")) seed = line;
      if (line.starts_with("U")) public_key = line;
    }
    if (seed.empty() || public_key.empty()) {
      return absl::FailedPreconditionError(
          StrCat(options.nkey_seed_file,
                 ": a NATS nkey file holds a user seed (SU…) and its public key (U…), one a line"));
    }
    std::lock_guard lock(seeds_mu);
    seeds.push_back(std::make_unique<std::string>(seed));
    natsOptions_SetNKey(opts, public_key.c_str(), SignNonce, seeds.back().get());
  } else if (!options.creds_file.empty()) {
    if (!std::ifstream(options.creds_file)) {
      return absl::FailedPreconditionError(
          StrCat(options.creds_file, ": cannot open the NATS credentials file"));
    }
    natsOptions_SetUserCredentialsFromFiles(opts, options.creds_file.c_str(), nullptr);
  }
  // TLS.
  if (!options.tls_ca_file.empty() || urls.find("tls://") != std::string::npos) {
    natsOptions_SetSecure(opts, true);
    if (!options.tls_ca_file.empty()) {
      s = natsOptions_LoadCATrustedCertificates(opts, options.tls_ca_file.c_str());
      if (s != NATS_OK) {
        return absl::FailedPreconditionError(
            StrCat(options.tls_ca_file, ": cannot load the NATS CA: ", LastError(s)));
      }
    }
  }
  if (!options.tls_cert_file.empty()) {
    s = natsOptions_LoadCertificatesChain(opts, options.tls_cert_file.c_str(),
                                          options.tls_key_file.c_str());
    if (s != NATS_OK) {
      return absl::FailedPreconditionError(StrCat(
          options.tls_cert_file, ": cannot load the NATS client certificate: ", LastError(s)));
    }
  }

  s = natsConnection_Connect(&link->nc_, opts);
  if (s != NATS_OK) {
    const std::string why = LastError(s);
    const bool auth = s == NATS_CONNECTION_AUTH_FAILED || s == NATS_NOT_PERMITTED ||
                      why.find("uthorization") != std::string::npos ||
                      why.find("uthentication") != std::string::npos;
    if (auth) {
      const std::string who = !options.user.empty() ? StrCat("user '", options.user, "'")
                              : !options.nkey_seed_file.empty() ? options.nkey_seed_file
                              : !options.creds_file.empty()     ? options.creds_file
                                                                : std::string("no credentials");
      return absl::UnauthenticatedError(
          StrCat("NATS at ", urls, " refused the credentials (", who, "): ", why));
    }
    if (s == NATS_SSL_ERROR || s == NATS_SECURE_CONNECTION_WANTED ||
        s == NATS_SECURE_CONNECTION_REQUIRED) {
      return absl::FailedPreconditionError(StrCat("NATS at ", urls, ": TLS: ", why));
    }
    return absl::UnavailableError(StrCat("cannot connect to NATS at ", urls, ": ", why));
  }
  jsOptions js_options;
  jsOptions_Init(&js_options);
  js_options.Wait = 1000;
  s = natsConnection_JetStream(&link->js_, link->nc_, &js_options);
  if (s != NATS_OK) return Unavailable("NATS JetStream", s);
  return link;
}

NatsLink::~NatsLink() {
  closing_.store(true);  // closing is not a disconnection to report
  if (js_ != nullptr) jsCtx_Destroy(js_);
  if (nc_ != nullptr) {
    natsConnection_FlushTimeout(nc_, 1000);
    natsConnection_Close(nc_);
    natsConnection_Destroy(nc_);
  }
}

void NatsLink::OnDisconnected(natsConnection* /*nc*/, void* closure) {
  auto* link = static_cast<NatsLink*>(closure);
  if (!link->closing_.load() && link->events_.disconnected) link->events_.disconnected();
}

void NatsLink::OnReconnected(natsConnection* /*nc*/, void* closure) {
  auto* link = static_cast<NatsLink*>(closure);
  link->reconnects_.fetch_add(1, std::memory_order_relaxed);
  if (link->events_.reconnected) link->events_.reconnected();
}

bool NatsLink::connected() const {
  return natsConnection_Status(nc_) == NATS_CONN_STATUS_CONNECTED;
}

std::string NatsLink::connected_url() const {
  char buffer[256] = {0};
  if (natsConnection_GetConnectedUrl(nc_, buffer, sizeof(buffer)) != NATS_OK) return "";
  return buffer;
}

absl::Status NatsLink::Publish(std::string_view subject, std::string_view data) {
  // The subject must be NUL-terminated: subjects are short, a stack copy avoids an allocation.
  char subject_z[512];
  if (subject.size() >= sizeof(subject_z)) {
    return absl::InvalidArgumentError(StrCat("NATS subject too long: ", subject));
  }
  std::memcpy(subject_z, subject.data(), subject.size());
  subject_z[subject.size()] = '\0';
  natsStatus s = natsConnection_Publish(nc_, subject_z, data.data(), static_cast<int>(data.size()));
  if (s != NATS_OK) return Unavailable(StrCat("NATS publish on ", subject), s);
  return absl::OkStatus();
}

absl::Status NatsLink::Flush(std::chrono::milliseconds timeout) {
  natsStatus s = natsConnection_FlushTimeout(nc_, timeout.count());
  if (s != NATS_OK) return Unavailable("NATS flush", s);
  return absl::OkStatus();
}

void NatsSubscription::OnMessage(natsConnection* /*nc*/, natsSubscription* /*sub*/, natsMsg* msg,
                                 void* closure) {
  auto* self = static_cast<NatsSubscription*>(closure);
  const char* reply = natsMsg_GetReply(msg);
  NatsMessage message{.subject = natsMsg_GetSubject(msg),
                      .data = std::string_view(natsMsg_GetData(msg),
                                               static_cast<size_t>(natsMsg_GetDataLength(msg))),
                      .reply = reply != nullptr ? std::string_view(reply) : std::string_view()};
  self->handler_(message);
  natsMsg_Destroy(msg);
}

namespace {

// Waits for a subscription's completion (its last handler call has returned).
struct Completion {
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  static void Done(void* closure) {
    auto* c = static_cast<Completion*>(closure);
    std::lock_guard lock(c->mu);
    c->done = true;
    c->cv.notify_all();
  }
};

}  // namespace

absl::StatusOr<std::unique_ptr<NatsSubscription>> NatsLink::Subscribe(const std::string& subject,
                                                                      Handler handler,
                                                                      int max_pending) {
  auto subscription = std::unique_ptr<NatsSubscription>(new NatsSubscription());
  subscription->handler_ = std::move(handler);
  natsStatus s = natsConnection_Subscribe(&subscription->sub_, nc_, subject.c_str(),
                                          &NatsSubscription::OnMessage, subscription.get());
  if (s != NATS_OK) return Unavailable(StrCat("NATS subscribe to ", subject), s);
  natsSubscription_SetPendingLimits(subscription->sub_, max_pending, 256 * 1024 * 1024);
  return subscription;
}

NatsSubscription::~NatsSubscription() {
  if (sub_ == nullptr) return;
  Completion completion;
  const bool waits =
      natsSubscription_SetOnCompleteCB(sub_, &Completion::Done, &completion) == NATS_OK;
  if (natsSubscription_Unsubscribe(sub_) == NATS_OK && waits) {
    std::unique_lock lock(completion.mu);
    completion.cv.wait_for(lock, std::chrono::seconds(2), [&] { return completion.done; });
  }
  natsSubscription_Destroy(sub_);
}

int64_t NatsSubscription::dropped() const {
  int64_t dropped = 0;
  natsSubscription_GetDropped(sub_, &dropped);
  return dropped;
}

absl::StatusOr<std::string> NatsLink::Request(const std::string& subject, std::string_view data,
                                              std::chrono::milliseconds timeout) {
  natsMsg* reply = nullptr;
  natsStatus s = natsConnection_Request(&reply, nc_, subject.c_str(), data.data(),
                                        static_cast<int>(data.size()), timeout.count());
  if (s == NATS_TIMEOUT) {
    return absl::DeadlineExceededError(
        StrCat("NATS request on ", subject, ": no reply in ", timeout.count(), " ms"));
  }
  if (s == NATS_NO_RESPONDERS) {
    return absl::UnavailableError(StrCat("NATS request on ", subject, ": nobody answers"));
  }
  if (s != NATS_OK) return Unavailable(StrCat("NATS request on ", subject), s);
  std::string out(natsMsg_GetData(reply), static_cast<size_t>(natsMsg_GetDataLength(reply)));
  natsMsg_Destroy(reply);
  return out;
}

absl::StatusOr<std::vector<std::string>> NatsLink::RequestAll(const std::string& subject,
                                                              std::string_view data,
                                                              std::chrono::milliseconds window,
                                                              size_t expected) {
  natsInbox* inbox = nullptr;
  if (natsInbox_Create(&inbox) != NATS_OK) return absl::InternalError("natsInbox_Create");
  natsSubscription* sub = nullptr;
  natsStatus s = natsConnection_SubscribeSync(&sub, nc_, inbox);
  if (s == NATS_OK) {
    s = natsConnection_PublishRequest(nc_, subject.c_str(), inbox, data.data(),
                                      static_cast<int>(data.size()));
  }
  std::vector<std::string> replies;
  if (s == NATS_OK) {
    const auto deadline = std::chrono::steady_clock::now() + window;
    while (replies.size() < expected) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) break;
      natsMsg* msg = nullptr;
      if (natsSubscription_NextMsg(&msg, sub, left.count()) != NATS_OK) break;
      if (!natsMsg_IsNoResponders(msg)) {
        replies.emplace_back(natsMsg_GetData(msg), static_cast<size_t>(natsMsg_GetDataLength(msg)));
      }
      natsMsg_Destroy(msg);
    }
  }
  if (sub != nullptr) {
    natsSubscription_Unsubscribe(sub);
    natsSubscription_Destroy(sub);
  }
  natsInbox_Destroy(inbox);
  if (s != NATS_OK) return Unavailable(StrCat("NATS request on ", subject), s);
  return replies;
}

// ---------------------------------------------------------------------------------------------
// Key-value buckets

absl::StatusOr<std::unique_ptr<KvBucket>> NatsLink::OpenBucket(const std::string& name,
                                                               std::chrono::milliseconds ttl,
                                                               int history, int replicas) {
  auto bucket = std::unique_ptr<KvBucket>(new KvBucket());
  bucket->name_ = name;
  natsStatus s = js_KeyValue(&bucket->kv_, js_, name.c_str());
  if (s == NATS_OK) return bucket;
  if (s != NATS_NOT_FOUND) return Unavailable(StrCat("NATS key-value bucket ", name), s);
  kvConfig config;
  kvConfig_Init(&config);
  config.Bucket = name.c_str();
  config.History = static_cast<uint8_t>(std::clamp(history, 1, 64));
  // libnats 3.4 passes TTL to the stream's max_age as it is: nanoseconds.
  config.TTL = std::chrono::duration_cast<std::chrono::nanoseconds>(ttl).count();
  config.Replicas = std::clamp(replicas, 1, 5);
  config.StorageType = js_FileStorage;
  s = js_CreateKeyValue(&bucket->kv_, js_, &config);
  if (s != NATS_OK) {
    // Another node created it in the meantime.
    if (js_KeyValue(&bucket->kv_, js_, name.c_str()) == NATS_OK) return bucket;
    return Unavailable(StrCat("creating the NATS key-value bucket ", name,
                              " (is JetStream enabled on the NATS server?)"),
                       s);
  }
  return bucket;
}

KvBucket::~KvBucket() {
  if (kv_ != nullptr) kvStore_Destroy(kv_);
}

absl::StatusOr<std::optional<KvBucket::Entry>> KvBucket::Get(const std::string& key) const {
  kvEntry* entry = nullptr;
  natsStatus s = kvStore_Get(&entry, kv_, key.c_str());
  if (s == NATS_NOT_FOUND) return std::optional<Entry>();
  if (s != NATS_OK) return Unavailable(StrCat("NATS ", name_, " get ", key), s);
  Entry out{.value = std::string(static_cast<const char*>(kvEntry_Value(entry)),
                                 static_cast<size_t>(kvEntry_ValueLen(entry))),
            .revision = kvEntry_Revision(entry)};
  kvEntry_Destroy(entry);
  return std::optional<Entry>(std::move(out));
}

namespace {

bool WrongLastSequence() {
  const char* text = nats_GetLastError(nullptr);
  return text != nullptr &&
         (std::strstr(text, "wrong last sequence") != nullptr ||
          std::strstr(text, "10071") != nullptr || std::strstr(text, "key exists") != nullptr);
}

}  // namespace

absl::StatusOr<uint64_t> KvBucket::Create(const std::string& key, std::string_view value) {
  uint64_t revision = 0;
  natsStatus s =
      kvStore_Create(&revision, kv_, key.c_str(), value.data(), static_cast<int>(value.size()));
  if (s == NATS_OK) return revision;
  if (s == NATS_ERR && WrongLastSequence()) {
    return absl::AlreadyExistsError(StrCat("NATS ", name_, ": ", key, " is set"));
  }
  return Unavailable(StrCat("NATS ", name_, " create ", key), s);
}

absl::StatusOr<uint64_t> KvBucket::Update(const std::string& key, std::string_view value,
                                          uint64_t last) {
  uint64_t revision = 0;
  natsStatus s = kvStore_Update(&revision, kv_, key.c_str(), value.data(),
                                static_cast<int>(value.size()), last);
  if (s == NATS_OK) return revision;
  if (s == NATS_ERR && WrongLastSequence()) {
    return absl::AbortedError(StrCat("NATS ", name_, ": ", key, " changed since revision ", last));
  }
  return Unavailable(StrCat("NATS ", name_, " update ", key), s);
}

absl::StatusOr<uint64_t> KvBucket::Put(const std::string& key, std::string_view value) {
  uint64_t revision = 0;
  natsStatus s =
      kvStore_Put(&revision, kv_, key.c_str(), value.data(), static_cast<int>(value.size()));
  if (s != NATS_OK) return Unavailable(StrCat("NATS ", name_, " put ", key), s);
  return revision;
}

absl::Status KvBucket::Delete(const std::string& key) {
  natsStatus s = kvStore_Delete(kv_, key.c_str());
  if (s != NATS_OK) return Unavailable(StrCat("NATS ", name_, " delete ", key), s);
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::string>> KvBucket::Keys() const {
  kvKeysList list;
  natsStatus s = kvStore_Keys(&list, kv_, nullptr);
  if (s == NATS_NOT_FOUND) return std::vector<std::string>();
  if (s != NATS_OK) return Unavailable(StrCat("NATS ", name_, " keys"), s);
  std::vector<std::string> out(list.Keys, list.Keys + list.Count);
  kvKeysList_Destroy(&list);
  return out;
}

}  // namespace posecast::server
