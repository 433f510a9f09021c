#include "tests/ops/ops_test_util.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <fstream>
#include <sstream>
#include <thread>

#include "tests/server/server_test_util.h"

namespace posecast::ops_testing {
namespace {

bool IsNameStart(char c) {
  return std::isalpha(static_cast<unsigned char>(c)) != 0 || c == '_' || c == ':';
}
bool IsNameChar(char c) { return IsNameStart(c) || std::isdigit(static_cast<unsigned char>(c)); }

}  // namespace

ChildProcess::ChildProcess(const std::vector<std::string>& argv, std::string log_path)
    : pid_(testing::SpawnProcess(argv, log_path)), log_path_(std::move(log_path)) {}

ChildProcess::~ChildProcess() {
  if (pid_ > 0) Stop(std::chrono::seconds(10));
}

bool ChildProcess::running() {
  if (pid_ <= 0) return false;
  int status = 0;
  if (waitpid(pid_, &status, WNOHANG) == pid_) {
    pid_ = -1;
    return false;
  }
  return true;
}

int ChildProcess::Wait(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return -1;
  const int code = testing::WaitExit(pid_, timeout);
  pid_ = -1;
  return code;
}

int ChildProcess::Stop(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return -1;
  kill(pid_, SIGTERM);
  return Wait(timeout);
}

std::string ChildProcess::log() const { return testing::ReadFile(log_path_); }

int RunToExit(const std::vector<std::string>& argv, std::string* output,
              std::chrono::milliseconds timeout) {
  char pattern[] = "/tmp/posecast_ops_run_XXXXXX";
  int fd = mkstemp(pattern);
  if (fd < 0) return -1;
  close(fd);
  pid_t pid = testing::SpawnProcess(argv, pattern);
  const int code = testing::WaitExit(pid, timeout);
  *output = testing::ReadFile(pattern);
  unlink(pattern);
  return code;
}

bool IsExecutable(const std::string& path) { return access(path.c_str(), X_OK) == 0; }

int FreeLoopbackPort() {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof(addr);
  int port = -1;
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0 &&
      getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0) {
    port = ntohs(addr.sin_port);
  }
  close(fd);
  return port;
}

std::string HttpGet(int port, const std::string& path, int* status) {
  httplib::Client client("127.0.0.1", port);
  client.set_connection_timeout(5);
  client.set_read_timeout(10);
  auto res = client.Get(path.c_str());
  if (status != nullptr) *status = res ? res->status : -1;
  return res ? res->body : std::string();
}

nlohmann::json PromQuery(int port, const std::string& expr, std::string* error) {
  httplib::Client client("127.0.0.1", port);
  client.set_connection_timeout(5);
  client.set_read_timeout(10);
  httplib::Params params = {{"query", expr}};
  auto res = client.Post("/api/v1/query", params);
  if (!res) {
    *error = "no answer from Prometheus on port " + std::to_string(port);
    return nullptr;
  }
  nlohmann::json json = nlohmann::json::parse(res->body, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) {
    *error = "HTTP " + std::to_string(res->status) + ", not JSON: " + res->body;
    return nullptr;
  }
  return json;
}

std::set<std::string> MetricNamesIn(const std::string& text, const std::string& prefix) {
  std::set<std::string> names;
  size_t i = 0;
  while (i < text.size()) {
    if (IsNameStart(text[i]) && (i == 0 || !IsNameChar(text[i - 1]))) {
      size_t end = i;
      while (end < text.size() && IsNameChar(text[end])) ++end;
      std::string word = text.substr(i, end - i);
      if (word.compare(0, prefix.size(), prefix) == 0) names.insert(word);
      i = end;
    } else {
      ++i;
    }
  }
  return names;
}

std::set<std::string> ExposedSampleNames(const std::string& exposition) {
  std::set<std::string> names;
  std::istringstream lines(exposition);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#') continue;
    size_t end = 0;
    while (end < line.size() && IsNameChar(line[end])) ++end;
    if (end > 0) names.insert(line.substr(0, end));
  }
  return names;
}

bool ReplaceOnce(std::string* text, const std::string& from, const std::string& to) {
  const size_t at = text->find(from);
  if (at == std::string::npos || text->find(from, at + 1) != std::string::npos) return false;
  text->replace(at, from.size(), to);
  return true;
}

}  // namespace posecast::ops_testing
