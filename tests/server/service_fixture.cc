#include "tests/server/service_fixture.h"

#include <grpcpp/support/client_interceptor.h>
#include <gtest/gtest.h>

#include <utility>
#include <vector>

#include "posecast/server/takes.h"

namespace posecast::testing {
namespace {

// Adds "authorization: <value>" to every call's initial metadata.
class AuthorizationInterceptor : public grpc::experimental::Interceptor {
 public:
  explicit AuthorizationInterceptor(const std::string& value) : value_(value) {}
  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(
            grpc::experimental::InterceptionHookPoints::PRE_SEND_INITIAL_METADATA)) {
      methods->GetSendInitialMetadata()->emplace("authorization", value_);
    }
    methods->Proceed();
  }

 private:
  const std::string value_;
};

class AuthorizationInterceptorFactory
    : public grpc::experimental::ClientInterceptorFactoryInterface {
 public:
  explicit AuthorizationInterceptorFactory(std::string value) : value_(std::move(value)) {}
  grpc::experimental::Interceptor* CreateClientInterceptor(
      grpc::experimental::ClientRpcInfo* /*info*/) override {
    return new AuthorizationInterceptor(value_);
  }

 private:
  const std::string value_;
};

}  // namespace

InProcessServer::InProcessServer(InProcessServerOptions options) : db_path_(options.db_path) {
  if (!options.tokens.empty()) {
    absl::StatusOr<server::TokenTable> table =
        server::TokenTable::Parse(options.tokens, "tokens.txt");
    if (!table.ok()) {
      ADD_FAILURE() << "the fixture's tokens: " << table.status();
      return;
    }
    tokens_ = std::make_unique<server::TokenStore>(*std::move(table));
  }
  engine_ = std::make_unique<server::Engine>(options.engine, &metrics_);
  // Before Load: the service sets the engine's frame encoder, which the workers use.
  service_ = std::make_unique<server::PoseCastService>(options.service, engine_.get(), &metrics_,
                                                       tokens_.get());
  if (options.takes) {
    takes_dir_ = dir_.File("takes");
    server::TakeStoreOptions take_options;
    take_options.metrics = &metrics_;
    absl::StatusOr<std::unique_ptr<server::TakeStore>> takes =
        server::TakeStore::Open(takes_dir_, take_options);
    if (!takes.ok()) {
      ADD_FAILURE() << "the fixture's take store: " << takes.status();
      return;
    }
    service_->SetTakeStore(*std::move(takes));
  }
  if (options.load) {
    if (absl::Status loaded = Load(); !loaded.ok()) {
      ADD_FAILURE() << "the fixture's engine: " << loaded;
      return;
    }
  }
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
  builder.RegisterService(service_.get());
  server_ = builder.BuildAndStart();
  if (server_ == nullptr || port_ == 0) {
    ADD_FAILURE() << "the fixture cannot listen on 127.0.0.1";
    server_.reset();
  }
}

InProcessServer::~InProcessServer() {
  if (service_) {
    service_->StopPublishers();
    if (loaded_) engine_->WaitIdle(std::chrono::steady_clock::now() + std::chrono::seconds(5));
    service_->DrainStreams();
  }
  if (server_) server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
  if (engine_) engine_->Stop();
  server_.reset();
  service_.reset();
  engine_.reset();
}

absl::Status InProcessServer::Load() {
  absl::Status status = engine_->Load(db_path_);
  loaded_ = status.ok();
  return status;
}

absl::Status InProcessServer::ReloadTokens(const std::string& text) {
  if (tokens_ == nullptr) return absl::FailedPreconditionError("authentication is off");
  absl::StatusOr<server::TokenTable> table = server::TokenTable::Parse(text, "tokens.txt");
  if (!table.ok()) return table.status();
  tokens_->Replace(*std::move(table));
  return absl::OkStatus();
}

std::shared_ptr<grpc::Channel> InProcessServer::Channel(
    std::optional<std::string> authorization) const {
  std::vector<std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>> factories;
  if (authorization) {
    factories.push_back(std::make_unique<AuthorizationInterceptorFactory>(*authorization));
  }
  grpc::ChannelArguments args;
  args.SetInt("grpc.use_local_subchannel_pool", 1);  // a connection of its own per stub
  return grpc::experimental::CreateCustomChannelWithInterceptors(
      address(), grpc::InsecureChannelCredentials(), args, std::move(factories));
}

std::unique_ptr<v1::PoseCast::Stub> InProcessServer::Stub(const std::string& token) const {
  return v1::PoseCast::NewStub(
      Channel(token.empty() ? std::nullopt : std::optional<std::string>("Bearer " + token)));
}

std::unique_ptr<v1::PoseCast::Stub> InProcessServer::StubWithAuthorization(
    const std::string& value) const {
  return v1::PoseCast::NewStub(Channel(value));
}

void SetDeadline(grpc::ClientContext* context, std::chrono::milliseconds timeout) {
  context->set_deadline(std::chrono::system_clock::now() + timeout);
}

}  // namespace posecast::testing
