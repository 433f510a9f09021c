// A link-time fake of hidapi: fake_hidapi.cc defines the hid_* functions the agent calls, and
// agent tests link it instead of libhidapi. Tests script devices and what reads return.
#ifndef POSECAST_TESTS_AGENT_FAKE_HIDAPI_H_
#define POSECAST_TESTS_AGENT_FAKE_HIDAPI_H_

#include <cstdint>
#include <string>
#include <vector>

namespace posecast::agent::fake_hid {

// One scripted hid_read_timeout result: a report, a timeout (returns 0) or an error (−1).
struct ReadStep {
  enum Kind { kReport, kTimeout, kError } kind = kReport;
  std::vector<uint8_t> bytes;
};

void Reset();  // no devices, counters zero
void AddDevice(uint16_t vid, uint16_t pid, const std::string& path, const std::string& serial);
void MakeUnopenable(const std::string& path);
void Script(const std::string& path, std::vector<ReadStep> steps);  // appended
// After the script: reads time out (0) forever.

int opens();
int closes();
int reads();
int last_read_timeout_ms();

}  // namespace posecast::agent::fake_hid

#endif  // POSECAST_TESTS_AGENT_FAKE_HIDAPI_H_
