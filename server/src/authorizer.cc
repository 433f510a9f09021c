#include "posecast/server/authorizer.h"

#include <array>

#include "posecast/core/str_cat.h"

namespace posecast::server {
namespace {

constexpr RoleSet kAnyRole{.admin = true, .viewer = true, .publisher = true};
constexpr RoleSet kViewerOrAdmin{.admin = true, .viewer = true, .publisher = false};
constexpr RoleSet kAdminOrPublisher{.admin = true, .viewer = false, .publisher = true};
constexpr RoleSet kAdminOnly{.admin = true, .viewer = false, .publisher = false};

constexpr std::string_view kCalibrationRefusal = "calibration needs the admin or a publish token";
constexpr std::string_view kTakesRefusal = "recording takes needs the admin or a publish token";

// One rule per RPC, in Rpc order (checked by a static_assert below and by the unit test).
constexpr std::array<AccessRule, kNumRpcs> kRules = {{
    {Rpc::kPublish, "Publish", kAdminOrPublisher, "a viewer token may not publish", Scope::kPublish,
     ScopeActor::kFrame, "publish", false},
    {Rpc::kSubscribe, "Subscribe", kViewerOrAdmin, "subscribing needs a viewer or admin token",
     Scope::kNone, ScopeActor::kNone, "", false},
    {Rpc::kListActors, "ListActors", kViewerOrAdmin, "listing actors needs a viewer or admin token",
     Scope::kNone, ScopeActor::kNone, "", false},
    {Rpc::kGetActor, "GetActor", kAnyRole, "", Scope::kView, ScopeActor::kRequest, "read", false},
    {Rpc::kCreateActor, "CreateActor", kAdminOnly, "creating actors needs the admin token",
     Scope::kNone, ScopeActor::kNone, "", false},
    {Rpc::kDeleteActor, "DeleteActor", kAdminOnly, "deleting actors needs the admin token",
     Scope::kNone, ScopeActor::kNone, "", false},
    {Rpc::kGetSkeleton, "GetSkeleton", kAnyRole, "", Scope::kView, ScopeActor::kRequestIfSet,
     "read", false},
    {Rpc::kStartCalibration, "StartCalibration", kAdminOrPublisher, kCalibrationRefusal,
     Scope::kAdminister, ScopeActor::kRequest, "calibrate", false},
    {Rpc::kCapturePose, "CapturePose", kAdminOrPublisher, kCalibrationRefusal, Scope::kAdminister,
     ScopeActor::kSession, "calibrate", false},
    {Rpc::kFinishCalibration, "FinishCalibration", kAdminOrPublisher, kCalibrationRefusal,
     Scope::kAdminister, ScopeActor::kSession, "calibrate", false},
    {Rpc::kCancelCalibration, "CancelCalibration", kAdminOrPublisher, kCalibrationRefusal,
     Scope::kAdminister, ScopeActor::kSession, "calibrate", false},
    {Rpc::kResetCalibration, "ResetCalibration", kAdminOrPublisher, kCalibrationRefusal,
     Scope::kAdminister, ScopeActor::kRequest, "calibrate", false},
    {Rpc::kImportCalibration, "ImportCalibration", kAdminOrPublisher, kCalibrationRefusal,
     Scope::kAdminister, ScopeActor::kRequest, "calibrate", false},
    {Rpc::kExportCalibration, "ExportCalibration", kAnyRole, "", Scope::kView, ScopeActor::kRequest,
     "read", false},
    {Rpc::kStartTake, "StartTake", kAdminOrPublisher, kTakesRefusal, Scope::kAdminister,
     ScopeActor::kRequest, "record", false},
    {Rpc::kStopTake, "StopTake", kAdminOrPublisher, kTakesRefusal, Scope::kAdminister,
     ScopeActor::kTake, "record", /*lookup_before_role=*/true},
    {Rpc::kListTakes, "ListTakes", kAnyRole, "", Scope::kView, ScopeActor::kRequestIfSet, "read",
     false},
    {Rpc::kDownloadTake, "DownloadTake", kAnyRole, "", Scope::kView, ScopeActor::kTake, "read",
     /*lookup_before_role=*/true},
    {Rpc::kDeleteTake, "DeleteTake", kAdminOrPublisher, kTakesRefusal, Scope::kAdminister,
     ScopeActor::kTake, "record", /*lookup_before_role=*/true},
    {Rpc::kWatchStats, "WatchStats", kViewerOrAdmin, "watching stats needs a viewer or admin token",
     Scope::kNone, ScopeActor::kNone, "", false},
}};

constexpr bool RulesInRpcOrder() {
  for (int i = 0; i < kNumRpcs; ++i) {
    if (static_cast<int>(kRules[i].rpc) != i) return false;
  }
  return true;
}
static_assert(RulesInRpcOrder(), "kRules must list every Rpc once, in Rpc order");

bool Covers(Scope scope, const TokenGrant& grant, std::string_view actor) {
  switch (scope) {
    case Scope::kNone:
      return true;
    case Scope::kView:
      return grant.MayView(actor);
    case Scope::kAdminister:
      return grant.MayAdminister(actor);
    case Scope::kPublish:
      return grant.MayPublish(actor);
  }
  return false;
}

}  // namespace

std::span<const AccessRule> AccessRules() { return kRules; }

const AccessRule& AccessRuleFor(Rpc rpc) { return kRules[static_cast<int>(rpc)]; }

Authorizer::Authorizer(const TokenStore* tokens, ServiceMetrics* metrics)
    : tokens_(tokens), metrics_(metrics) {}

Caller Authorizer::Authenticate(std::optional<std::string_view> authorization) const {
  Caller caller;
  if (tokens_ == nullptr) return caller;
  if (!authorization) {
    metrics_->reject(RejectKind::kUnauthenticated).Add();
    caller.status = grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                                 "missing 'authorization: Bearer <token>' metadata");
    return caller;
  }
  std::optional<std::string_view> token = ParseBearer(*authorization);
  if (!token) {
    metrics_->reject(RejectKind::kUnauthenticated).Add();
    caller.status =
        grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "expected 'authorization: Bearer <token>'");
    return caller;
  }
  TokenStore::Lookup lookup = tokens_->Find(*token);
  if (lookup.grant == nullptr) {
    metrics_->reject(RejectKind::kUnauthenticated).Add();
    caller.status = grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "unknown token");
    return caller;
  }
  caller.grant = lookup.grant;
  caller.table = std::move(lookup.table);
  caller.token = std::string(*token);
  caller.generation = lookup.generation;
  return caller;
}

grpc::Status Authorizer::Authorize(Rpc rpc, const Caller& caller,
                                   std::optional<std::string_view> actor) const {
  if (!caller.status.ok()) return caller.status;
  if (caller.grant == nullptr) return grpc::Status::OK;
  const AccessRule& rule = AccessRuleFor(rpc);
  if (rule.lookup_before_role && !actor) return grpc::Status::OK;
  if (!rule.roles.Has(caller.grant->role)) return Forbidden(std::string(rule.role_refusal));
  if (actor && !Covers(rule.scope, *caller.grant, *actor)) {
    return Forbidden(StrCat("this token may not ", rule.scope_verb, " actor '", *actor, "'"));
  }
  return grpc::Status::OK;
}

bool Authorizer::InScope(Rpc rpc, const Caller& caller, std::string_view actor) const {
  return caller.grant == nullptr || Covers(AccessRuleFor(rpc).scope, *caller.grant, actor);
}

grpc::Status Authorizer::Recheck(Rpc rpc, Caller* caller) const {
  if (tokens_ == nullptr || caller->generation == tokens_->generation()) return grpc::Status::OK;
  TokenStore::Lookup lookup = tokens_->Find(caller->token);
  if (lookup.grant == nullptr) {
    metrics_->reject(RejectKind::kUnauthenticated).Add();
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        "the token was revoked (the server reloaded its tokens file)");
  }
  caller->grant = lookup.grant;
  caller->table = std::move(lookup.table);
  caller->generation = lookup.generation;
  return Authorize(rpc, *caller);
}

grpc::Status Authorizer::Forbidden(std::string what) const {
  metrics_->reject(RejectKind::kPermissionDenied).Add();
  return grpc::Status(grpc::StatusCode::PERMISSION_DENIED, std::move(what));
}

}  // namespace posecast::server
