#include "tests/ops/ops_test_util.h"

#include <httplib.h>

#include <cctype>
#include <sstream>

namespace posecast::ops_testing {
namespace {

bool IsNameStart(char c) {
  return std::isalpha(static_cast<unsigned char>(c)) != 0 || c == '_' || c == ':';
}
bool IsNameChar(char c) { return IsNameStart(c) || std::isdigit(static_cast<unsigned char>(c)); }

}  // namespace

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
