// Helpers for the operations tests (e2e_test): the Prometheus HTTP API, and metric names in PromQL
// and exposition text. Child processes (Prometheus, promtool, posecast-bench) and free loopback
// ports are tests/common's, brought into this namespace.
#ifndef POSECAST_TESTS_OPS_OPS_TEST_UTIL_H_
#define POSECAST_TESTS_OPS_OPS_TEST_UTIL_H_

#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "tests/common/net.h"
#include "tests/common/process.h"

namespace posecast::ops_testing {

using posecast::testing::ChildProcess;
using posecast::testing::FreeLoopbackPort;
using posecast::testing::IsExecutable;
using posecast::testing::RunProcess;

// HTTP on 127.0.0.1. `status` receives the HTTP status (-1 when no answer).
std::string HttpGet(int port, const std::string& path, int* status = nullptr);

// POST /api/v1/query (form-encoded); the decoded JSON answer (null JSON when unreachable or
// not JSON, with the reason in *error).
nlohmann::json PromQuery(int port, const std::string& expr, std::string* error);

// Every metric name in a PromQL expression that starts with `prefix` (e.g. "posecast_").
std::set<std::string> MetricNamesIn(const std::string& text, const std::string& prefix);

// The sample names of a Prometheus text exposition (name before `{` or the value).
std::set<std::string> ExposedSampleNames(const std::string& exposition);

// Replaces the only occurrence of `from` in *text; false when it occurs zero or several times.
bool ReplaceOnce(std::string* text, const std::string& from, const std::string& to);

}  // namespace posecast::ops_testing

#endif  // POSECAST_TESTS_OPS_OPS_TEST_UTIL_H_
