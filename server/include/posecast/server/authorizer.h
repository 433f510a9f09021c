// Who may call what (docs/service.md, "Authorisation"): one table from each posecast.v1.PoseCast
// RPC to the roles it admits and the actor scope the caller's token must cover, applied by the
// service before any handler runs — and again before each frame of a stream, once the tokens
// were reloaded (TokenStore::Replace). Refusals are UNAUTHENTICATED (no, a malformed or an
// unknown token; a stream's token revoked) and PERMISSION_DENIED (wrong role, actor out of
// scope), each counted in ServiceMetrics::rejects. Without a TokenStore (no --tokens) every
// caller may do everything.
//
// Thread-safety: Authorizer is immutable once built and safe from any thread; a StreamAccess
// belongs to one stream and is touched by one thread at a time (the reactor's serialisation).
#ifndef POSECAST_SERVER_AUTHORIZER_H_
#define POSECAST_SERVER_AUTHORIZER_H_

#include <grpcpp/support/status.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "posecast/server/metrics.h"
#include "posecast/server/tokens.h"

namespace posecast::server {

// Every RPC of posecast.v1.PoseCast, in the order of the .proto.
enum class Rpc : int {
  kPublish = 0,
  kSubscribe,
  kListActors,
  kGetActor,
  kCreateActor,
  kDeleteActor,
  kGetSkeleton,
  kStartCalibration,
  kCapturePose,
  kFinishCalibration,
  kCancelCalibration,
  kResetCalibration,
  kImportCalibration,
  kExportCalibration,
  kStartTake,
  kStopTake,
  kListTakes,
  kDownloadTake,
  kDeleteTake,
  kWatchStats,
  kCount
};
inline constexpr int kNumRpcs = static_cast<int>(Rpc::kCount);

// Which roles pass an RPC's role check.
struct RoleSet {
  bool admin = false;
  bool viewer = false;
  bool publisher = false;
  bool Has(Role role) const {
    return role == Role::kAdmin ? admin : role == Role::kViewer ? viewer : publisher;
  }
};

// What the token must cover of the actor in scope.
enum class Scope {
  kNone,        // no actor: the role decides
  kView,        // TokenGrant::MayView: viewer and admin any actor, a publisher its own
  kAdminister,  // TokenGrant::MayAdminister: the admin, or the actor's publisher
  kPublish,     // TokenGrant::MayPublish: the admin, or the actor's publisher
};

// Where the actor in scope comes from.
enum class ScopeActor {
  kNone,
  kRequest,       // the request's `actor`
  kRequestIfSet,  // the request's `actor` when it is not empty (empty: no actor, no scope)
  kSession,       // the actor of the calibration session named by the request
  kTake,          // the actor of the take named by the request
  kFrame,         // each SensorFrame's `actor` (Publish: checked per frame)
};

struct AccessRule {
  Rpc rpc;
  std::string_view name;  // the RPC's name in posecast.v1.PoseCast ("Publish")
  RoleSet roles;
  // PERMISSION_DENIED's message when the caller's role is not in `roles`.
  std::string_view role_refusal;
  Scope scope;
  ScopeActor actor;
  // PERMISSION_DENIED's message when the actor is out of scope reads "this token may not
  // <scope_verb> actor '<actor>'".
  std::string_view scope_verb;
  // The named session or take is looked up (its not-found or unavailable status first) before
  // the role is checked; otherwise the role is checked on arrival, before anything is looked up.
  bool lookup_before_role = false;
};

// The table, one rule per RPC, indexed by Rpc.
std::span<const AccessRule> AccessRules();
const AccessRule& AccessRuleFor(Rpc rpc);

// The caller of one call or stream, as authenticated.
struct Caller {
  grpc::Status status;                // not OK: refuse the call with it (already counted)
  const TokenGrant* grant = nullptr;  // null when authentication is off
  // What the grant came from (it lives as long as `table`), for streams to check it again.
  std::shared_ptr<const TokenTable> table;
  std::string token;
  uint64_t generation = 0;
};

class Authorizer {
 public:
  // `tokens` null: no authentication. `metrics` counts the refusals (never null).
  Authorizer(const TokenStore* tokens, ServiceMetrics* metrics);

  // The caller from the value of its "authorization" metadata (nullopt: none was sent):
  // UNAUTHENTICATED "missing 'authorization: Bearer <token>' metadata", "expected
  // 'authorization: Bearer <token>'" (another form) or "unknown token", each counted.
  Caller Authenticate(std::optional<std::string_view> authorization) const;

  // Whether `caller` may call `rpc`, for the actor in scope `actor` (nullopt: not known yet — a
  // session or take still to be looked up, a stream before its first frame — or no actor). In
  // this order: the authentication's status; the role (unless the rule looks up first and
  // `actor` is not known yet); the scope, when `actor` is given and the rule has one.
  grpc::Status Authorize(Rpc rpc, const Caller& caller,
                         std::optional<std::string_view> actor = std::nullopt) const;

  // The scope alone, uncounted, for what a call shows rather than refuses (ListTakes lists the
  // takes of the actors in scope only). True without authentication.
  bool InScope(Rpc rpc, const Caller& caller, std::string_view actor) const;

  // For a stream, before each frame: nothing while no reload happened since `caller`
  // authenticated (one atomic load); else the token is looked up again — UNAUTHENTICATED
  // "the token was revoked (the server reloaded its tokens file)", counted, when it is gone;
  // else `caller` takes its current grant and the role is checked again.
  grpc::Status Recheck(Rpc rpc, Caller* caller) const;

  bool enabled() const { return tokens_ != nullptr; }

 private:
  grpc::Status Forbidden(std::string what) const;

  const TokenStore* const tokens_;
  ServiceMetrics* const metrics_;
};

// A stream's standing authorisation, made by the service when it admitted the stream and
// handed to the stream's reactor, which asks it before each frame.
class StreamAccess {
 public:
  StreamAccess(const Authorizer* authorizer, Rpc rpc, Caller caller)
      : authorizer_(authorizer), rpc_(rpc), caller_(std::move(caller)) {}

  // Recheck, then (for Publish) the frame's actor against the rule's scope.
  grpc::Status Check(std::optional<std::string_view> actor = std::nullopt) {
    if (grpc::Status s = authorizer_->Recheck(rpc_, &caller_); !s.ok()) return s;
    if (!actor) return grpc::Status::OK;
    return authorizer_->Authorize(rpc_, caller_, actor);
  }

 private:
  const Authorizer* authorizer_;
  Rpc rpc_;
  Caller caller_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_AUTHORIZER_H_
