// The fake hidapi (see fake_hidapi.h). Implements exactly the hid_* functions posecast_agent
// uses; the linker resolves them here instead of in libhidapi.
#include "fake_hidapi.h"

#include <hidapi/hidapi.h>

#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <set>

struct hid_device_ {
  std::string path;
};

namespace posecast::agent::fake_hid {
namespace {

struct Device {
  uint16_t vid = 0;
  uint16_t pid = 0;
  std::string path;
  std::wstring serial;
};

struct World {
  std::mutex mu;
  std::vector<Device> devices;
  std::set<std::string> unopenable;
  std::map<std::string, std::deque<ReadStep>> scripts;
  int opens = 0;
  int closes = 0;
  int reads = 0;
  int last_timeout_ms = 0;
};

World& world() {
  static World w;
  return w;
}

}  // namespace

void Reset() {
  World& w = world();
  std::lock_guard<std::mutex> lock(w.mu);
  w.devices.clear();
  w.unopenable.clear();
  w.scripts.clear();
  w.opens = w.closes = w.reads = w.last_timeout_ms = 0;
}

void AddDevice(uint16_t vid, uint16_t pid, const std::string& path, const std::string& serial) {
  World& w = world();
  std::lock_guard<std::mutex> lock(w.mu);
  w.devices.push_back(Device{vid, pid, path, std::wstring(serial.begin(), serial.end())});
}

void MakeUnopenable(const std::string& path) {
  World& w = world();
  std::lock_guard<std::mutex> lock(w.mu);
  w.unopenable.insert(path);
}

void Script(const std::string& path, std::vector<ReadStep> steps) {
  World& w = world();
  std::lock_guard<std::mutex> lock(w.mu);
  for (ReadStep& s : steps) w.scripts[path].push_back(std::move(s));
}

int opens() { return world().opens; }
int closes() { return world().closes; }
int reads() { return world().reads; }
int last_read_timeout_ms() { return world().last_timeout_ms; }

}  // namespace posecast::agent::fake_hid

using posecast::agent::fake_hid::ReadStep;
using posecast::agent::fake_hid::world;

extern "C" {

int hid_init(void) { return 0; }
int hid_exit(void) { return 0; }

hid_device_info* hid_enumerate(unsigned short vendor_id, unsigned short product_id) {
  auto& w = world();
  std::lock_guard<std::mutex> lock(w.mu);
  hid_device_info* head = nullptr;
  hid_device_info** tail = &head;
  for (const auto& d : w.devices) {
    if ((vendor_id != 0 && d.vid != vendor_id) || (product_id != 0 && d.pid != product_id)) {
      continue;
    }
    auto* info = new hid_device_info{};
    info->path = strdup(d.path.c_str());
    info->vendor_id = d.vid;
    info->product_id = d.pid;
    info->serial_number = wcsdup(d.serial.c_str());
    info->product_string = wcsdup(L"fake tracker");
    *tail = info;
    tail = &info->next;
  }
  return head;
}

void hid_free_enumeration(hid_device_info* devs) {
  while (devs != nullptr) {
    hid_device_info* next = devs->next;
    free(devs->path);
    free(devs->serial_number);
    free(devs->product_string);
    delete devs;
    devs = next;
  }
}

hid_device* hid_open_path(const char* path) {
  auto& w = world();
  std::lock_guard<std::mutex> lock(w.mu);
  if (w.unopenable.count(path)) return nullptr;
  for (const auto& d : w.devices) {
    if (d.path == path) {
      ++w.opens;
      return new hid_device_{path};
    }
  }
  return nullptr;
}

void hid_close(hid_device* dev) {
  auto& w = world();
  {
    std::lock_guard<std::mutex> lock(w.mu);
    ++w.closes;
  }
  delete dev;
}

int hid_read_timeout(hid_device* dev, unsigned char* data, size_t length, int milliseconds) {
  auto& w = world();
  std::lock_guard<std::mutex> lock(w.mu);
  ++w.reads;
  w.last_timeout_ms = milliseconds;
  auto& script = w.scripts[dev->path];
  if (script.empty()) return 0;
  ReadStep step = std::move(script.front());
  script.pop_front();
  switch (step.kind) {
    case ReadStep::kTimeout:
      return 0;
    case ReadStep::kError:
      return -1;
    case ReadStep::kReport:
      break;
  }
  const size_t n = std::min(length, step.bytes.size());
  std::memcpy(data, step.bytes.data(), n);
  return static_cast<int>(n);
}

const wchar_t* hid_error(hid_device* dev) {
  return dev == nullptr ? L"no such device (fake)" : L"device disconnected (fake)";
}

}  // extern "C"
