#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <string>
#include <thread>

#include "posecast/client/posecast_c.h"

extern "C" int posecast_c_check_null_arguments(void);
extern "C" int posecast_c_check_unreachable(const char* server, int timeout_ms);

namespace {

using ::testing::HasSubstr;

// A loopback port with nothing listening: bind one, note it, close it.
int UnusedPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  socklen_t len = sizeof(addr);
  getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  close(fd);
  return ntohs(addr.sin_port);
}

TEST(CApiTest, NullArgumentsFromC) { EXPECT_EQ(posecast_c_check_null_arguments(), 0); }

TEST(CApiTest, UnreachableServerIsUnavailable) {
  const std::string server = "127.0.0.1:" + std::to_string(UnusedPort());
  EXPECT_EQ(posecast_c_check_unreachable(server.c_str(), 300), POSECAST_ERROR_UNAVAILABLE);
  EXPECT_THAT(posecast_last_error(), HasSubstr("cannot reach posecast server at " + server));
}

TEST(CApiTest, BadTimeoutIsInvalidArgument) {
  posecast_client_options options;
  posecast_client_options_init(&options);
  options.server = "127.0.0.1:1";
  options.rpc_timeout_ms = 0;
  posecast_client* client = nullptr;
  EXPECT_EQ(posecast_connect(&options, &client), POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(posecast_last_error(), HasSubstr("rpc_timeout must be > 0 ms, got 0"));
  EXPECT_EQ(client, nullptr);
}

TEST(CApiTest, HalfAClientKeyPairIsInvalidArgument) {
  posecast_client_options options;
  posecast_client_options_init(&options);
  options.server = "127.0.0.1:1";
  options.use_tls = 1;
  options.client_cert_pem = "-----BEGIN CERTIFICATE-----";
  posecast_client* client = nullptr;
  EXPECT_EQ(posecast_connect(&options, &client), POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(posecast_last_error(), HasSubstr("needs both client_cert_pem and client_key_pem"));
}

TEST(CApiTest, CallsOnNullHandlesFailCleanly) {
  posecast_actor_list* list = nullptr;
  EXPECT_EQ(posecast_list_actors(nullptr, &list), POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(posecast_last_error(), HasSubstr("list_actors: client or out is NULL"));
  posecast_skeleton* skeleton = nullptr;
  EXPECT_EQ(posecast_get_skeleton(nullptr, "a", &skeleton), POSECAST_ERROR_INVALID_ARGUMENT);
  posecast_subscription* sub = nullptr;
  posecast_subscribe_options so;
  posecast_subscribe_options_init(&so);
  EXPECT_EQ(posecast_subscribe(nullptr, &so, nullptr, nullptr, &sub),
            POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(posecast_subscribe_pull(nullptr, &so, &sub), POSECAST_ERROR_INVALID_ARGUMENT);
  posecast_pose pose;
  EXPECT_EQ(posecast_subscription_pop(nullptr, 0, &pose), POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(posecast_last_error(), HasSubstr("subscription_pop: subscription or out is NULL"));
  EXPECT_EQ(posecast_subscription_wait_connected(nullptr, 0), POSECAST_ERROR_INVALID_ARGUMENT);
  posecast_subscription_stats stats;
  EXPECT_EQ(posecast_subscription_stats_get(nullptr, &stats), POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(posecast_actor_list_size(nullptr), 0);
  EXPECT_EQ(posecast_actor_list_name(nullptr, 0), nullptr);
  EXPECT_EQ(posecast_skeleton_num_joints(nullptr), 0);
  EXPECT_EQ(posecast_skeleton_num_dofs(nullptr), 0);
  EXPECT_EQ(posecast_skeleton_joint_name(nullptr, 0), nullptr);
  EXPECT_EQ(posecast_skeleton_joint_parent(nullptr, 0), -1);
  EXPECT_EQ(posecast_skeleton_dof_name(nullptr, 0), nullptr);
  double dofs[1] = {0};
  posecast_transform out[1];
  EXPECT_EQ(posecast_skeleton_forward_kinematics(nullptr, dofs, 1, out, 1),
            POSECAST_ERROR_INVALID_ARGUMENT);
}

TEST(CApiTest, ATokenFileThatCannotBeReadOrATokenAsWellIsAConnectError) {
  posecast_client_options options;
  posecast_client_options_init(&options);
  options.server = "127.0.0.1:1";
  options.token_file = "/nonexistent/posecast.token";
  posecast_client* client = nullptr;
  EXPECT_EQ(posecast_connect(&options, &client), POSECAST_ERROR_NOT_FOUND);
  EXPECT_THAT(posecast_last_error(), HasSubstr("/nonexistent/posecast.token"));
  EXPECT_EQ(client, nullptr);
  options.token = "a-token-0123456789";
  EXPECT_EQ(posecast_connect(&options, &client), POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(posecast_last_error(), HasSubstr("give token or token_file, not both"));
}

TEST(CApiTest, LastErrorIsPerThread) {
  posecast_client* client = nullptr;
  EXPECT_EQ(posecast_connect(nullptr, &client), POSECAST_ERROR_INVALID_ARGUMENT);
  std::string other;
  std::thread([&] { other = posecast_last_error(); }).join();
  EXPECT_EQ(other, "");
  EXPECT_THAT(posecast_last_error(), HasSubstr("options is NULL"));
}

TEST(CApiTest, StatusNames) {
  EXPECT_STREQ(posecast_status_name(POSECAST_OK), "OK");
  EXPECT_STREQ(posecast_status_name(POSECAST_ERROR_UNAVAILABLE), "UNAVAILABLE");
  EXPECT_STREQ(posecast_status_name(POSECAST_ERROR_WRONG_MODE), "WRONG_MODE");
  EXPECT_STREQ(posecast_status_name(static_cast<posecast_status>(999)), "UNKNOWN");
}

TEST(CApiTest, OptionDefaults) {
  posecast_client_options c;
  posecast_client_options_init(&c);
  EXPECT_EQ(c.server, nullptr);
  EXPECT_EQ(c.token, nullptr);
  EXPECT_EQ(c.token_file, nullptr);
  EXPECT_EQ(c.use_tls, 0);
  EXPECT_EQ(c.rpc_timeout_ms, 5000);
  EXPECT_EQ(c.connect_timeout_ms, 5000);
  posecast_subscribe_options s;
  posecast_subscribe_options_init(&s);
  EXPECT_EQ(s.actor, nullptr);
  EXPECT_EQ(s.wait_for_actor, 1);
  EXPECT_EQ(s.pull_queue_capacity, 64);
  EXPECT_EQ(s.global_transforms, 0);
}

}  // namespace
