// The deploy/ monitoring configuration against the real thing: promtool on the Prometheus files,
// the Grafana dashboard's structure, and a real Prometheus scraping a real posecast-server under
// posecast-bench load, evaluating the alert rules and answering every dashboard query.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/ops/ops_test_util.h"
#include "tests/server/server_process.h"
#include "tests/server/server_test_util.h"

namespace posecast {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using ::testing::HasSubstr;
using Json = nlohmann::json;

const std::string kDeploy = POSECAST_DEPLOY_DIR;
const std::string kPrometheus = POSECAST_PROMETHEUS_BIN;
const std::string kPromtool = POSECAST_PROMTOOL_BIN;

// The five stage histograms of server/src/metrics.cc (docs/metrics.md).
const std::vector<std::string> kStageHistograms = {
    "posecast_ingest_seconds", "posecast_queue_wait_seconds", "posecast_solve_seconds",
    "posecast_fanout_seconds", "posecast_end_to_end_seconds"};

// Scrape and rule evaluation interval of the test's Prometheus.
constexpr const char* kTestInterval = "1s";
// What the dashboard's Grafana variables stand for in the test's queries.
const std::map<std::string, std::string> kGrafanaVariables = {{"$__rate_interval", "30s"},
                                                              {"$instance", ".*"}};

std::string Substitute(std::string expr) {
  for (const auto& [variable, value] : kGrafanaVariables) {
    for (size_t at = expr.find(variable); at != std::string::npos;
         at = expr.find(variable, at + value.size())) {
      expr.replace(at, variable.size(), value);
    }
  }
  return expr;
}

// Every PromQL expression in the dashboard: panel targets and query variables.
std::vector<std::string> DashboardExpressions(const Json& dashboard) {
  std::vector<std::string> exprs;
  for (const Json& panel : dashboard["panels"]) {
    if (!panel.contains("targets")) continue;
    for (const Json& target : panel["targets"]) exprs.push_back(target.value("expr", ""));
  }
  for (const Json& variable : dashboard["templating"]["list"]) {
    if (variable.value("type", "") == "query") exprs.push_back(variable.value("definition", ""));
  }
  return exprs;
}

Json LoadDashboard() {
  const std::string text = testing::ReadFile(kDeploy + "/grafana/posecast.json");
  Json json = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(json.is_discarded()) << "deploy/grafana/posecast.json is not valid JSON";
  return json;
}

std::set<std::string> AlertNamesInFile() {
  const std::string text = testing::ReadFile(kDeploy + "/prometheus/alerts.yml");
  std::set<std::string> names;
  const std::regex alert(R"(^\s*-\s*alert:\s*([A-Za-z0-9_]+)\s*$)");
  std::istringstream lines(text);
  std::string line;
  std::smatch m;
  while (std::getline(lines, line)) {
    if (std::regex_match(line, m, alert)) names.insert(m[1]);
  }
  return names;
}

TEST(OpsDeployTest, PromtoolAcceptsTheConfigAndTheRulesPassTheirUnitTests) {
  if (!ops_testing::IsExecutable(kPromtool)) {
    GTEST_SKIP() << kPromtool << " is absent: install the Debian package prometheus "
                 << "(scripts/setup.sh does)";
  }
  std::string output;
  EXPECT_EQ(ops_testing::RunProcess(
                {kPromtool, "check", "config", kDeploy + "/prometheus/prometheus.yml"}, &output,
                seconds(60)),
            0)
      << output;
  // check config also checks the rule files it names.
  EXPECT_THAT(output,
              HasSubstr("SUCCESS: " + std::to_string(AlertNamesInFile().size()) + " rules found"));
  EXPECT_EQ(
      ops_testing::RunProcess({kPromtool, "test", "rules", kDeploy + "/prometheus/alerts_test.yml"},
                              &output, seconds(60)),
      0)
      << output;
  EXPECT_THAT(output, HasSubstr("SUCCESS"));
}

TEST(OpsDeployTest, RuleUnitTestsCoverEveryAlert) {
  const std::string tests = testing::ReadFile(kDeploy + "/prometheus/alerts_test.yml");
  const std::set<std::string> names = AlertNamesInFile();
  EXPECT_GE(names.size(), 8u);
  for (const std::string& name : names) {
    EXPECT_THAT(tests, HasSubstr("alertname: " + name + "\n")) << name << " has no unit test";
  }
}

TEST(OpsDeployTest, DashboardUsesTheDatasourceVariableAndCoversEveryStage) {
  const Json dashboard = LoadDashboard();
  ASSERT_TRUE(dashboard.is_object());
  EXPECT_FALSE(dashboard.value("uid", "").empty());
  EXPECT_FALSE(dashboard.value("title", "").empty());

  bool has_datasource_variable = false;
  for (const Json& variable : dashboard["templating"]["list"]) {
    if (variable.value("name", "") == "datasource") {
      has_datasource_variable = true;
      EXPECT_EQ(variable.value("type", ""), "datasource");
      EXPECT_EQ(variable.value("query", ""), "prometheus");
    } else {
      EXPECT_EQ(variable["datasource"]["uid"], "${datasource}") << variable.dump();
    }
  }
  EXPECT_TRUE(has_datasource_variable);

  std::set<int> ids;
  std::string all_exprs;
  for (const Json& panel : dashboard["panels"]) {
    const std::string title = panel.value("title", "");
    EXPECT_TRUE(ids.insert(panel.value("id", -1)).second) << "duplicate panel id in " << title;
    const Json& pos = panel["gridPos"];
    EXPECT_GE(pos.value("x", -1), 0) << title;
    EXPECT_LE(pos.value("x", 0) + pos.value("w", 0), 24) << title;
    EXPECT_GT(pos.value("h", 0), 0) << title;
    if (panel.value("type", "") == "row") continue;
    EXPECT_EQ(panel["datasource"]["uid"], "${datasource}") << title;
    ASSERT_TRUE(panel.contains("targets") && !panel["targets"].empty()) << title;
    std::set<std::string> ref_ids;
    for (const Json& target : panel["targets"]) {
      EXPECT_EQ(target["datasource"]["uid"], "${datasource}") << title;
      EXPECT_TRUE(ref_ids.insert(target.value("refId", "")).second) << title;
      EXPECT_FALSE(target.value("expr", "").empty()) << title;
      all_exprs += target.value("expr", "") + "\n";
    }
  }
  // p50, p90 and p99 of every stage histogram, end to end included.
  for (const std::string& stage : kStageHistograms) {
    for (const char* q : {"0.5", "0.9", "0.99"}) {
      EXPECT_THAT(all_exprs, HasSubstr(std::string("histogram_quantile(") + q +
                                       ", sum by (instance, le) (rate(" + stage + "_bucket"))
          << stage << " p" << q;
    }
  }
  for (const char* name : {"posecast_frames_in_total", "posecast_frames_out_total",
                           "posecast_frames_dropped_total", "posecast_frames_missed_total",
                           "posecast_rejects_total", "posecast_actors", "posecast_subscribers"}) {
    EXPECT_THAT(all_exprs, HasSubstr(name));
  }
  EXPECT_THAT(all_exprs, HasSubstr("sum by (reason) (rate(posecast_rejects_total"));
}

// A real posecast-server (with tokens) under posecast-bench load, scraped every second by a real
// Prometheus that runs deploy/prometheus/prometheus.yml (targets and intervals rewritten for the
// test) with deploy/prometheus/alerts.yml.
class OpsStackTest : public ::testing::Test {
 protected:
  static constexpr const char* kAdminToken = "ops-admin-token-0123456789";

  void SetUp() override {
    if (!ops_testing::IsExecutable(kPrometheus)) {
      GTEST_SKIP() << kPrometheus << " is absent: install the Debian package prometheus "
                   << "(scripts/setup.sh does)";
    }
    testing::WriteFile(dir_.File("tokens"), std::string("admin ") + kAdminToken + "\n");
    testing::WriteFile(dir_.File("admin.token"), std::string(kAdminToken) + "\n");
    server_ = std::make_unique<testing::ServerProcess>(
        std::vector<std::string>{"--tokens", dir_.File("tokens")});
    ASSERT_TRUE(server_->started());
    ASSERT_TRUE(
        testing::WaitServing(testing::InsecureChannel(server_->address()).get(), seconds(60)))
        << server_->log();
  }

  void TearDown() override {
    if (bench_) bench_->Stop();
    if (prometheus_) prometheus_->Stop();
    if (server_) {
      EXPECT_EQ(server_->Stop(), 0) << server_->log();
    }
  }

  // Writes the test's prometheus.yml beside a copy of alerts.yml and starts Prometheus.
  void StartPrometheus() {
    std::string config = testing::ReadFile(kDeploy + "/prometheus/prometheus.yml");
    const std::string target = "127.0.0.1:" + std::to_string(server_->metrics_port());
    for (const auto& [from, to] : std::vector<std::pair<std::string, std::string>>{
             {"scrape_interval: 5s", std::string("scrape_interval: ") + kTestInterval},
             {"scrape_timeout: 4s", std::string("scrape_timeout: ") + kTestInterval},
             {"evaluation_interval: 5s", std::string("evaluation_interval: ") + kTestInterval},
             {"'127.0.0.1:9464'", "'" + target + "'"}}) {
      ASSERT_TRUE(ops_testing::ReplaceOnce(&config, from, to))
          << "deploy/prometheus/prometheus.yml: expected exactly one '" << from << "'";
    }
    testing::WriteFile(dir_.File("prometheus.yml"), config);
    testing::WriteFile(dir_.File("alerts.yml"),
                       testing::ReadFile(kDeploy + "/prometheus/alerts.yml"));
    // A port that was free a moment ago may be taken by the time Prometheus binds it: retry.
    for (int attempt = 0; attempt < 3; ++attempt) {
      prometheus_port_ = ops_testing::FreeLoopbackPort();
      ASSERT_GT(prometheus_port_, 0);
      const std::string tsdb = dir_.File("tsdb" + std::to_string(attempt));
      prometheus_ = std::make_unique<ops_testing::ChildProcess>(
          std::vector<std::string>{
              kPrometheus, "--config.file=" + dir_.File("prometheus.yml"),
              "--storage.tsdb.path=" + tsdb,
              "--web.listen-address=127.0.0.1:" + std::to_string(prometheus_port_)},
          dir_.File("prometheus.log"));
      const auto deadline = std::chrono::steady_clock::now() + seconds(60);
      while (std::chrono::steady_clock::now() < deadline && prometheus_->running()) {
        int status = 0;
        ops_testing::HttpGet(prometheus_port_, "/-/ready", &status);
        if (status == 200) return;
        std::this_thread::sleep_for(milliseconds(200));
      }
      const std::string log = prometheus_->log();
      prometheus_->Stop();
      if (log.find("address already in use") == std::string::npos) {
        FAIL() << "Prometheus did not become ready; log:\n" << log;
      }
    }
    FAIL() << "Prometheus found no free port in 3 attempts";
  }

  // Polls `expr` until `accept` holds for its result vector; the last answer.
  Json QueryUntil(const std::string& expr, const std::function<bool(const Json&)>& accept,
                  std::chrono::seconds timeout) {
    Json answer;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      std::string error;
      answer = ops_testing::PromQuery(prometheus_port_, expr, &error);
      if (answer.is_object() && answer.value("status", "") == "success" &&
          accept(answer["data"]["result"])) {
        return answer;
      }
      std::this_thread::sleep_for(milliseconds(500));
    }
    return answer;
  }

  testing::TempDir dir_;
  std::unique_ptr<testing::ServerProcess> server_;
  std::unique_ptr<ops_testing::ChildProcess> prometheus_;
  std::unique_ptr<ops_testing::ChildProcess> bench_;
  int prometheus_port_ = 0;
};

double SampleValue(const Json& sample) {
  // "value": [ <unix time>, "<value as string>" ]
  return std::strtod(sample["value"][1].get<std::string>().c_str(), nullptr);
}

TEST_F(OpsStackTest, PrometheusScrapesTheServerUnderLoadEvaluatesTheAlertsAndTheDashboard) {
  ASSERT_NO_FATAL_FAILURE(StartPrometheus());

  // Wait for the first scrapes, so that the rejects below are an increase Prometheus sees.
  Json up = QueryUntil(
      "up{job=\"posecast\"} == 1", [](const Json& r) { return r.size() == 1; }, seconds(60));
  ASSERT_EQ(up["data"]["result"].size(), 1u) << up.dump() << "\n" << prometheus_->log();

  bench_ = std::make_unique<ops_testing::ChildProcess>(
      std::vector<std::string>{POSECAST_BENCH_BIN, "--server", server_->address(), "--actors", "2",
                               "--subscribers", "2", "--rate", "40", "--seconds", "30", "--warmup",
                               "0.5", "--token-file", dir_.File("admin.token"), "--json",
                               dir_.File("bench.json")},
      dir_.File("bench.log"));

  // Three calls without a token: posecast_rejects_total{reason="unauthenticated"} += 3.
  {
    auto stub = v1::PoseCast::NewStub(testing::InsecureChannel(server_->address()));
    for (int i = 0; i < 3; ++i) {
      grpc::ClientContext context;
      testing::Prepare(&context, "");
      v1::ListActorsRequest request;
      v1::ListActorsResponse response;
      EXPECT_EQ(stub->ListActors(&context, request, &response).error_code(),
                grpc::StatusCode::UNAUTHENTICATED);
    }
  }

  // The p99 end-to-end latency over the last 30 s, from the server's histogram.
  const std::string p99 =
      "histogram_quantile(0.99, sum by (le) (rate(posecast_end_to_end_seconds_bucket[30s])))";
  Json answer = QueryUntil(
      p99, [](const Json& r) { return r.size() == 1 && std::isfinite(SampleValue(r[0])); },
      seconds(90));
  ASSERT_EQ(answer["data"]["result"].size(), 1u) << answer.dump() << "\n" << bench_->log();
  const double p99_s = SampleValue(answer["data"]["result"][0]);
  ASSERT_TRUE(std::isfinite(p99_s)) << answer.dump();
  // Positive and within the histogram's finite buckets (the largest bound is 2.5 s).
  EXPECT_GT(p99_s, 0.0);
  EXPECT_LE(p99_s, 2.5);

  // Accepted frames flow: 2 actors at 40 Hz.
  answer = QueryUntil(
      "sum(rate(posecast_frames_in_total[10s]))",
      [](const Json& r) { return r.size() == 1 && SampleValue(r[0]) > 20.0; }, seconds(30));
  ASSERT_EQ(answer["data"]["result"].size(), 1u) << answer.dump();
  EXPECT_GT(SampleValue(answer["data"]["result"][0]), 20.0) << answer.dump();

  // Per actor: each of the bench's two actors has its own accepted-frame rate and one publisher.
  answer = QueryUntil(
      "sum by (actor) (rate(posecast_actor_frames_in_total[10s])) > 10 and on (actor) "
      "sum by (actor) (posecast_actor_publishers) == 1",
      [](const Json& r) { return r.size() == 2; }, seconds(30));
  std::set<std::string> actors;
  for (const Json& sample : answer["data"]["result"]) {
    actors.insert(sample["metric"].value("actor", ""));
  }
  EXPECT_EQ(actors, (std::set<std::string>{"bench-0", "bench-1"})) << answer.dump();

  // Every rule of alerts.yml is loaded, evaluated and healthy; then the alert states follow
  // from the load: rejects (unauthenticated) active, input flowing, server ready and up.
  const std::set<std::string> file_alerts = AlertNamesInFile();
  ASSERT_FALSE(file_alerts.empty());
  std::map<std::string, Json> rules;
  const auto deadline = std::chrono::steady_clock::now() + seconds(30);
  while (std::chrono::steady_clock::now() < deadline) {
    rules.clear();
    const Json api = Json::parse(ops_testing::HttpGet(prometheus_port_, "/api/v1/rules"), nullptr,
                                 /*allow_exceptions=*/false);
    if (api.is_object() && api.contains("data")) {
      for (const Json& group : api["data"]["groups"]) {
        for (const Json& rule : group["rules"]) rules[rule.value("name", "")] = rule;
      }
    }
    bool all_evaluated = rules.size() == file_alerts.size();
    for (const auto& [name, rule] : rules) {
      all_evaluated = all_evaluated && rule.value("lastEvaluation", "").rfind("0001-", 0) != 0;
    }
    const bool rejects_active = rules.count("PosecastFramesRejected") != 0 &&
                                rules["PosecastFramesRejected"].value("state", "") != "inactive";
    if (all_evaluated && rejects_active) break;
    std::this_thread::sleep_for(milliseconds(500));
  }
  std::set<std::string> loaded;
  for (const auto& [name, rule] : rules) loaded.insert(name);
  EXPECT_EQ(loaded, file_alerts);
  for (const auto& [name, rule] : rules) {
    EXPECT_EQ(rule.value("health", ""), "ok") << name << ": " << rule.dump();
    EXPECT_EQ(rule.value("lastError", ""), "") << name;
    EXPECT_EQ(rule.value("type", ""), "alerting") << name;
  }
  ASSERT_EQ(rules.count("PosecastFramesRejected"), 1u);
  const Json& rejected = rules["PosecastFramesRejected"];
  EXPECT_NE(rejected.value("state", ""), "inactive") << rejected.dump();
  std::set<std::string> reasons;
  for (const Json& alert : rejected["alerts"]) reasons.insert(alert["labels"].value("reason", ""));
  EXPECT_EQ(reasons, std::set<std::string>{"unauthenticated"}) << rejected.dump();
  for (const char* quiet : {"PosecastInputStalled", "PosecastNotReady", "PosecastDown"}) {
    ASSERT_EQ(rules.count(quiet), 1u) << quiet;
    EXPECT_EQ(rules[quiet].value("state", ""), "inactive") << rules[quiet].dump();
  }

  // Every posecast_ metric the alerts and the dashboard name is exported by the server.
  const std::set<std::string> exposed =
      ops_testing::ExposedSampleNames(testing::HttpGet(server_->metrics_port(), "/metrics"));
  ASSERT_GT(exposed.size(), 20u);
  std::set<std::string> used;
  for (const auto& [name, rule] : rules) {
    for (const std::string& m : ops_testing::MetricNamesIn(rule.value("query", ""), "posecast_")) {
      used.insert(m);
    }
  }
  const Json dashboard = LoadDashboard();
  const std::vector<std::string> dashboard_exprs = DashboardExpressions(dashboard);
  ASSERT_GT(dashboard_exprs.size(), 20u);
  for (const std::string& expr : dashboard_exprs) {
    for (const std::string& m : ops_testing::MetricNamesIn(expr, "posecast_")) used.insert(m);
  }
  EXPECT_GE(used.size(), 15u);
  for (const std::string& name : used) {
    EXPECT_EQ(exposed.count(name), 1u) << name << " is used in deploy/ but not exported";
  }

  // Every dashboard query is valid PromQL and returns data under load.
  for (const std::string& raw : dashboard_exprs) {
    if (raw.rfind("label_values(", 0) == 0) {
      // A Grafana variable function, not PromQL: its metric must have an instance label.
      const std::string metric = raw.substr(13, raw.find(',') - 13);
      Json r = QueryUntil(
          "count by (instance) (" + metric + ")", [](const Json& v) { return !v.empty(); },
          seconds(5));
      EXPECT_FALSE(r["data"]["result"].empty()) << raw << ": " << r.dump();
      continue;
    }
    const std::string expr = Substitute(raw);
    // This stack is one server, no cluster: an edge's series (the cluster rows' role="edge"
    // panels) cannot exist here, so those queries need only be valid PromQL; every other query
    // must return data.
    const bool needs_an_edge = raw.find("role=\"edge\"") != std::string::npos;
    Json r = QueryUntil(
        expr, [](const Json& v) { return !v.empty(); }, needs_an_edge ? seconds(1) : seconds(10));
    ASSERT_TRUE(r.is_object()) << expr;
    EXPECT_EQ(r.value("status", ""), "success") << expr << ": " << r.dump();
    if (!needs_an_edge) {
      EXPECT_FALSE(r["data"]["result"].empty()) << expr << " returned no series";
    }
  }

  // The load ran to completion and nothing was rejected on the authorised streams.
  EXPECT_EQ(bench_->Wait(seconds(90)), 0) << bench_->log();
  bench_.reset();
  const Json report = Json::parse(testing::ReadFile(dir_.File("bench.json")), nullptr, false);
  ASSERT_TRUE(report.is_object()) << "bench wrote no JSON report";
  EXPECT_GT(report["frames_accepted"].get<int>(), 0);
  EXPECT_EQ(report["frames_rejected"].get<int>(), 0);
}

}  // namespace
}  // namespace posecast
