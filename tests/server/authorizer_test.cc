// The Authorizer on its own (no gRPC server): every RPC × every kind of caller — no
// authentication, no / a malformed / an unknown token, the admin, a viewer, the publisher of
// the actor, the publisher of another actor, the publisher of "*" — in and out of the actor's
// scope, with the exact status code, message and count of each refusal; the order of the
// checks around a session's or a take's lookup; the ListTakes filter; a stream's re-check after
// a token reload. The expectations are written out by hand, one row per RPC, as in
// docs/service.md's table.
#include "posecast/server/authorizer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <map>
#include <string>
#include <vector>

#include "google/protobuf/descriptor.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::server {
namespace {

constexpr char kAdmin[] = "admin-token-0123456789";

constexpr char kTokens[] =
    "admin   admin-token-0123456789\n"
    "viewer  viewer-token-0123456789\n"
    "publish alice-token-0123456789 alice\n"
    "publish bob-token-0123456789 bob\n"
    "publish any-token-0123456789 *\n";

TokenStore MakeStore(const std::string& text) {
  absl::StatusOr<TokenTable> table = TokenTable::Parse(text, "tokens.txt");
  EXPECT_TRUE(table.ok()) << table.status();
  return TokenStore(table.ok() ? *std::move(table) : TokenTable());
}

// The callers of the matrix, in column order.
enum Who {
  kNoToken,
  kMalformed,
  kUnknown,
  kAdminCaller,
  kViewerCaller,
  kPubAlice,
  kPubBob,
  kPubAny
};
constexpr Who kEveryCaller[] = {kNoToken,      kMalformed, kUnknown, kAdminCaller,
                                kViewerCaller, kPubAlice,  kPubBob,  kPubAny};

std::optional<std::string_view> Header(Who who) {
  switch (who) {
    case kNoToken:
      return std::nullopt;
    case kMalformed:
      return "Basic dXNlcjpwYXNz";
    case kUnknown:
      return "Bearer not-a-token-of-this-server";
    case kAdminCaller:
      return "Bearer admin-token-0123456789";
    case kViewerCaller:
      return "Bearer viewer-token-0123456789";
    case kPubAlice:
      return "Bearer alice-token-0123456789";
    case kPubBob:
      return "Bearer bob-token-0123456789";
    case kPubAny:
      return "bearer any-token-0123456789";  // the scheme is case-insensitive
  }
  return std::nullopt;
}

// What each RPC answers for actor "alice": "" = allowed, else PERMISSION_DENIED's message.
struct Row {
  Rpc rpc;
  std::string admin, viewer, pub_alice, pub_bob, pub_any;
};

const std::vector<Row>& Expected() {
  static const std::vector<Row>* rows = [] {
    const std::string read = "this token may not read actor 'alice'";
    const std::string calibrate = "this token may not calibrate actor 'alice'";
    const std::string record = "this token may not record actor 'alice'";
    const std::string cal_role = "calibration needs the admin or a publish token";
    const std::string take_role = "recording takes needs the admin or a publish token";
    return new std::vector<Row>{
        {Rpc::kPublish, "", "a viewer token may not publish", "",
         "this token may not publish actor 'alice'", ""},
        {Rpc::kSubscribe, "", "", "subscribing needs a viewer or admin token",
         "subscribing needs a viewer or admin token", "subscribing needs a viewer or admin token"},
        {Rpc::kListActors, "", "", "listing actors needs a viewer or admin token",
         "listing actors needs a viewer or admin token",
         "listing actors needs a viewer or admin token"},
        {Rpc::kGetActor, "", "", "", read, ""},
        {Rpc::kCreateActor, "", "creating actors needs the admin token",
         "creating actors needs the admin token", "creating actors needs the admin token",
         "creating actors needs the admin token"},
        {Rpc::kDeleteActor, "", "deleting actors needs the admin token",
         "deleting actors needs the admin token", "deleting actors needs the admin token",
         "deleting actors needs the admin token"},
        {Rpc::kGetSkeleton, "", "", "", read, ""},
        {Rpc::kStartCalibration, "", cal_role, "", calibrate, ""},
        {Rpc::kCapturePose, "", cal_role, "", calibrate, ""},
        {Rpc::kFinishCalibration, "", cal_role, "", calibrate, ""},
        {Rpc::kCancelCalibration, "", cal_role, "", calibrate, ""},
        {Rpc::kResetCalibration, "", cal_role, "", calibrate, ""},
        {Rpc::kImportCalibration, "", cal_role, "", calibrate, ""},
        {Rpc::kExportCalibration, "", "", "", read, ""},
        {Rpc::kStartTake, "", take_role, "", record, ""},
        {Rpc::kStopTake, "", take_role, "", record, ""},
        {Rpc::kListTakes, "", "", "", read, ""},
        {Rpc::kDownloadTake, "", "", "", read, ""},
        {Rpc::kDeleteTake, "", take_role, "", record, ""},
        {Rpc::kWatchStats, "", "", "watching stats needs a viewer or admin token",
         "watching stats needs a viewer or admin token",
         "watching stats needs a viewer or admin token"},
    };
  }();
  return *rows;
}

class AuthorizerTest : public ::testing::Test {
 protected:
  AuthorizerTest() : store_(MakeStore(kTokens)), authorizer_(&store_, &metrics_) {}

  uint64_t Count(RejectKind kind) const { return metrics_.rejects[static_cast<int>(kind)].value(); }

  ServiceMetrics metrics_;
  TokenStore store_;
  Authorizer authorizer_;
};

TEST_F(AuthorizerTest, TheTableHasOneRuleForEveryRpcOfTheWireServiceInItsOrder) {
  const google::protobuf::ServiceDescriptor* service =
      v1::SensorFrame::descriptor()->file()->FindServiceByName("PoseCast");
  ASSERT_NE(service, nullptr);
  ASSERT_EQ(service->method_count(), kNumRpcs);
  ASSERT_EQ(AccessRules().size(), static_cast<size_t>(kNumRpcs));
  for (int i = 0; i < kNumRpcs; ++i) {
    const AccessRule& rule = AccessRules()[i];
    EXPECT_EQ(static_cast<int>(rule.rpc), i);
    EXPECT_EQ(rule.name, service->method(i)->name());
    EXPECT_EQ(&AccessRuleFor(static_cast<Rpc>(i)), &rule);
    // A rule with a scope says where its actor comes from, and what it refuses.
    EXPECT_EQ(rule.scope == Scope::kNone, rule.actor == ScopeActor::kNone) << rule.name;
    EXPECT_EQ(rule.scope == Scope::kNone, rule.scope_verb.empty()) << rule.name;
    const bool every_role = rule.roles.admin && rule.roles.viewer && rule.roles.publisher;
    EXPECT_EQ(every_role, rule.role_refusal.empty()) << rule.name;
    EXPECT_TRUE(rule.roles.admin) << rule.name << ": the admin token may do everything";
  }
  ASSERT_EQ(Expected().size(), static_cast<size_t>(kNumRpcs));
}

TEST_F(AuthorizerTest, EveryRpcForEveryCallerInAndOutOfTheActorsScope) {
  for (const Row& row : Expected()) {
    const std::string name(AccessRuleFor(row.rpc).name);
    for (Who who : kEveryCaller) {
      SCOPED_TRACE(name + " caller " + std::to_string(who));
      const uint64_t unauthenticated = Count(RejectKind::kUnauthenticated);
      const uint64_t denied = Count(RejectKind::kPermissionDenied);
      Caller caller = authorizer_.Authenticate(Header(who));
      grpc::Status status = authorizer_.Authorize(row.rpc, caller, "alice");
      switch (who) {
        case kNoToken:
        case kMalformed:
        case kUnknown:
          EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED);
          EXPECT_EQ(status.error_message(),
                    who == kNoToken     ? "missing 'authorization: Bearer <token>' metadata"
                    : who == kMalformed ? "expected 'authorization: Bearer <token>'"
                                        : "unknown token");
          EXPECT_EQ(Count(RejectKind::kUnauthenticated), unauthenticated + 1);
          EXPECT_EQ(Count(RejectKind::kPermissionDenied), denied);
          continue;
        default:
          break;
      }
      EXPECT_EQ(Count(RejectKind::kUnauthenticated), unauthenticated);
      const std::string& want = who == kAdminCaller    ? row.admin
                                : who == kViewerCaller ? row.viewer
                                : who == kPubAlice     ? row.pub_alice
                                : who == kPubBob       ? row.pub_bob
                                                       : row.pub_any;
      if (want.empty()) {
        EXPECT_TRUE(status.ok()) << status.error_message();
        EXPECT_EQ(Count(RejectKind::kPermissionDenied), denied);
      } else {
        EXPECT_EQ(status.error_code(), grpc::StatusCode::PERMISSION_DENIED);
        EXPECT_EQ(status.error_message(), want);
        EXPECT_EQ(Count(RejectKind::kPermissionDenied), denied + 1);
      }
      // Another actor: the publisher of alice is now the one out of scope (when the rule has a
      // scope), the publisher of bob the one in it.
      if (AccessRuleFor(row.rpc).scope != Scope::kNone && who == kPubAlice && want.empty()) {
        grpc::Status other = authorizer_.Authorize(row.rpc, caller, "bob");
        EXPECT_EQ(other.error_code(), grpc::StatusCode::PERMISSION_DENIED);
        EXPECT_THAT(other.error_message(), ::testing::EndsWith(" actor 'bob'"));
      }
      if (AccessRuleFor(row.rpc).scope != Scope::kNone && who == kPubBob) {
        EXPECT_EQ(authorizer_.Authorize(row.rpc, caller, "bob").ok(), row.pub_alice.empty());
      }
    }
  }
}

TEST_F(AuthorizerTest, WithoutTokensEveryCallerMayCallEveryRpc) {
  Authorizer open(nullptr, &metrics_);
  EXPECT_FALSE(open.enabled());
  for (Who who : kEveryCaller) {
    Caller caller = open.Authenticate(Header(who));
    EXPECT_TRUE(caller.status.ok());
    EXPECT_EQ(caller.grant, nullptr);
    for (const AccessRule& rule : AccessRules()) {
      EXPECT_TRUE(open.Authorize(rule.rpc, caller, "alice").ok()) << rule.name;
      EXPECT_TRUE(open.Authorize(rule.rpc, caller).ok()) << rule.name;
      EXPECT_TRUE(open.InScope(rule.rpc, caller, "anyone"));
    }
    EXPECT_TRUE(open.Recheck(Rpc::kPublish, &caller).ok());
  }
  for (const Counter& c : metrics_.rejects) EXPECT_EQ(c.value(), 0u);
}

TEST_F(AuthorizerTest, ASessionsRoleIsCheckedBeforeItsLookupATakesAfter) {
  const Caller viewer = authorizer_.Authenticate(Header(kViewerCaller));
  const Caller bob = authorizer_.Authenticate(Header(kPubBob));
  // Calibration sessions: a viewer is refused before the session is looked up (so an unknown
  // session tells a viewer nothing), a publisher is admitted to the lookup.
  for (Rpc rpc : {Rpc::kCapturePose, Rpc::kFinishCalibration, Rpc::kCancelCalibration}) {
    grpc::Status s = authorizer_.Authorize(rpc, viewer);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_EQ(s.error_message(), "calibration needs the admin or a publish token");
    EXPECT_TRUE(authorizer_.Authorize(rpc, bob).ok());
  }
  // Takes named by the request: the take is looked up first (FAILED_PRECONDITION without
  // takes, NOT_FOUND), so before the lookup only the token counts.
  for (Rpc rpc : {Rpc::kStopTake, Rpc::kDeleteTake, Rpc::kDownloadTake}) {
    EXPECT_TRUE(authorizer_.Authorize(rpc, viewer).ok()) << AccessRuleFor(rpc).name;
    EXPECT_TRUE(authorizer_.Authorize(rpc, bob).ok()) << AccessRuleFor(rpc).name;
    grpc::Status unknown = authorizer_.Authorize(rpc, authorizer_.Authenticate(Header(kUnknown)));
    EXPECT_EQ(unknown.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  grpc::Status stop = authorizer_.Authorize(Rpc::kStopTake, viewer, "alice");
  EXPECT_EQ(stop.error_message(), "recording takes needs the admin or a publish token");
  // No actor asked for: the reference skeleton and the whole take list are for every token.
  EXPECT_TRUE(authorizer_.Authorize(Rpc::kGetSkeleton, bob).ok());
  EXPECT_TRUE(authorizer_.Authorize(Rpc::kListTakes, bob).ok());
  // A Publish stream opens for any publisher: its frames' actors are checked one by one.
  EXPECT_TRUE(authorizer_.Authorize(Rpc::kPublish, bob).ok());
  EXPECT_EQ(authorizer_.Authorize(Rpc::kPublish, viewer).error_message(),
            "a viewer token may not publish");
}

TEST_F(AuthorizerTest, ListTakesShowsOnlyTheActorsInTheCallersScope) {
  const Caller alice = authorizer_.Authenticate(Header(kPubAlice));
  const Caller viewer = authorizer_.Authenticate(Header(kViewerCaller));
  const Caller any = authorizer_.Authenticate(Header(kPubAny));
  const uint64_t denied = Count(RejectKind::kPermissionDenied);
  EXPECT_TRUE(authorizer_.InScope(Rpc::kListTakes, alice, "alice"));
  EXPECT_FALSE(authorizer_.InScope(Rpc::kListTakes, alice, "bob"));
  EXPECT_TRUE(authorizer_.InScope(Rpc::kListTakes, viewer, "bob"));
  EXPECT_TRUE(authorizer_.InScope(Rpc::kListTakes, any, "bob"));
  EXPECT_EQ(Count(RejectKind::kPermissionDenied), denied) << "a filter refuses nothing";
}

TEST_F(AuthorizerTest, AStreamIsCheckedAgainOnlyAfterAReload) {
  StreamAccess publish(&authorizer_, Rpc::kPublish, authorizer_.Authenticate(Header(kPubAlice)));
  StreamAccess subscribe(&authorizer_, Rpc::kSubscribe,
                         authorizer_.Authenticate(Header(kViewerCaller)));
  StreamAccess watch(&authorizer_, Rpc::kWatchStats,
                     authorizer_.Authenticate(Header(kAdminCaller)));
  EXPECT_TRUE(publish.Check("alice").ok());
  grpc::Status other = publish.Check("bob");
  EXPECT_EQ(other.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(other.error_message(), "this token may not publish actor 'bob'");
  EXPECT_TRUE(subscribe.Check().ok());
  EXPECT_TRUE(watch.Check().ok());

  // The reload: alice's token now publishes bob only, the viewer's became a publisher, the
  // admin's is gone.
  store_.Replace(
      *TokenTable::Parse("publish alice-token-0123456789 bob\n"
                         "publish viewer-token-0123456789 alice\n",
                         "tokens.txt"));
  const uint64_t unauthenticated = Count(RejectKind::kUnauthenticated);
  const uint64_t denied = Count(RejectKind::kPermissionDenied);
  grpc::Status moved = publish.Check("alice");
  EXPECT_EQ(moved.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(moved.error_message(), "this token may not publish actor 'alice'");
  EXPECT_TRUE(publish.Check("bob").ok());
  grpc::Status demoted = subscribe.Check();
  EXPECT_EQ(demoted.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(demoted.error_message(), "subscribing needs a viewer or admin token");
  grpc::Status revoked = watch.Check();
  EXPECT_EQ(revoked.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(revoked.error_message(), "the token was revoked (the server reloaded its tokens file)");
  EXPECT_EQ(Count(RejectKind::kUnauthenticated), unauthenticated + 1);
  EXPECT_EQ(Count(RejectKind::kPermissionDenied), denied + 2);
  // New calls see the new tokens too.
  EXPECT_EQ(authorizer_.Authenticate(Header(kAdminCaller)).status.error_message(), "unknown token");
}

TEST_F(AuthorizerTest, ACallerKeepsTheGrantItAuthenticatedWithThroughAReload) {
  Caller caller = authorizer_.Authenticate(Header(kAdminCaller));
  ASSERT_TRUE(caller.status.ok());
  ASSERT_NE(caller.grant, nullptr);
  EXPECT_EQ(caller.grant->role, Role::kAdmin);
  EXPECT_EQ(caller.token, kAdmin);
  store_.Replace(*TokenTable::Parse("viewer viewer-token-0123456789\n", "tokens.txt"));
  // A unary call in flight finishes with the grant it started with (the table it came from
  // lives as long as the caller).
  EXPECT_TRUE(authorizer_.Authorize(Rpc::kCreateActor, caller).ok());
  EXPECT_EQ(caller.grant->role, Role::kAdmin);
  // A stream asks again.
  EXPECT_EQ(authorizer_.Recheck(Rpc::kWatchStats, &caller).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
}

}  // namespace
}  // namespace posecast::server
