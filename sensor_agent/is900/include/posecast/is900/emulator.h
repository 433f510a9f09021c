// Is900Emulator: the tracker side of the protocol, for tests and the simulator. It answers the
// setup commands like the device, and streams binary or ASCII records of the enabled stations
// from a caller-supplied per-cycle pose generator at a paced rate (a pty or an in-memory link
// has no baud pacing, so the emulator paces itself), with fault injection.
//
// Commands (each ends with CR or LF; case-sensitive): `c`/`C` continuous off/on, `P` one record
// set, `S` status record, `l*` station states, `l<n>,<0|1>` disable/enable station n,
// `O<n>,<items…>` output list, `u`/`U` cm/inches, `f`/`F` binary/ASCII, `MT` millisecond
// timestamps, `MZ` zero the clock. Set commands are silent (no acknowledgement), as on the
// device. `W` and ^K (factory reset / EEPROM write) are counted and otherwise ignored; so are
// unknown or malformed commands.
//
// Power-on state: ASCII, inches, output list 2,4,1 on every station, stations 1…6 enabled,
// continuous output on, tracker clock at `initial_clock_s`.
//
// Faults: garbage bursts (random bytes before a record), split writes (a cycle written in
// pieces at random points with short pauses), and per-station windows (in seconds of stream
// time) in which a station is lost (keeps sending, tracking status 0) or silent (sends
// nothing). Deterministic for a seed.
#ifndef POSECAST_IS900_EMULATOR_H_
#define POSECAST_IS900_EMULATOR_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/is900/link.h"
#include "posecast/is900/protocol.h"

namespace posecast::is900 {

// One station's pose for a cycle, in the tracker frame (metres, X forward, Y right, Z down).
struct StationPose {
  bool present = false;  // false: the station sends nothing this cycle
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // station → tracker
  uint8_t tracking_status = 200;                                    // 0 = lost
  uint8_t buttons = 0;
};
using StationPoses = std::array<StationPose, kMaxStations>;  // index = station − 1

struct CycleInfo {
  uint64_t cycle = 0;           // 0, 1, 2, … cycles sent since the emulator started
  double stream_time_s = 0.0;   // seconds since the emulator started (host, paced)
  double tracker_time_s = 0.0;  // the timestamp the records carry (as float32 on the wire)
};

// Fills `poses` for one cycle; return false to end the stream. Called from the emulator thread.
using PoseSource = std::function<bool(const CycleInfo& info, StationPoses* poses)>;

struct StationFault {
  enum class Kind { kLost, kSilent };
  Kind kind = Kind::kLost;
  int station = 1;
  double start_s = 0.0;  // stream time
  double duration_s = 0.0;
};
// "lost:<station>:<start_s>:<duration_s>" or "silent:…", e.g. "silent:3:2.0:1.5".
absl::StatusOr<StationFault> ParseStationFault(std::string_view spec);

struct FaultOptions {
  double garbage_probability = 0.0;  // per cycle
  int garbage_max_bytes = 24;
  double split_probability = 0.0;  // per cycle
  int split_max_pieces = 4;
  std::vector<StationFault> station_faults;
  // Commands the emulator ignores entirely (no effect, no reply), e.g. {"S"}: for tests of the
  // driver's timeouts.
  std::vector<std::string> ignored_commands;
};

struct EmulatorOptions {
  double rate_hz = 60.0;
  int baud = 0;                 // > 0: also pace the bytes as a serial line would (10 bits a byte)
  bool later_firmware = false;  // 54-character status record
  std::string firmware_version = "4.27";
  std::string identification = "posecast IS-900 emulator";
  double initial_clock_s = 1000.0;  // tracker clock at start (MZ zeroes it)
  double clock_drift_ppm = 0.0;     // tracker clock rate error
  uint64_t seed = 1;
  FaultOptions faults;
  absl::Status Validate() const;
};

struct EmulatorStats {
  std::atomic<uint64_t> cycles{0};
  std::atomic<uint64_t> records{0};
  std::atomic<uint64_t> bytes_sent{0};
  std::atomic<uint64_t> bytes_dropped{0};  // writes that timed out (nobody reading)
  std::atomic<uint64_t> garbage_bytes{0};
  std::atomic<uint64_t> split_cycles{0};
  std::atomic<uint64_t> lost_records{0};  // sent with tracking status 0 by a fault
  std::atomic<uint64_t> silenced_records{0};
  std::atomic<uint64_t> commands{0};
  std::atomic<uint64_t> unknown_commands{0};
  std::atomic<uint64_t> forbidden_commands{0};  // W or ^K
};

class Is900Emulator {
 public:
  // `options` must be valid (see Validate()).
  Is900Emulator(const EmulatorOptions& options, PoseSource source);

  // Serves `link` until *stop is set, the source ends (OK) or the link fails (its error).
  absl::Status Run(Link* link, const std::atomic<bool>* stop);

  const EmulatorStats& stats() const { return stats_; }
  // Commands received, in order (without terminators); safe to read after Run() returned.
  const std::vector<std::string>& command_log() const { return command_log_; }

 private:
  struct Writer;
  void HandleInput(std::span<const uint8_t> bytes, Writer* out);
  void HandleCommand(std::string_view command, Writer* out);
  void AppendCycle(bool poll, Writer* out, std::vector<uint8_t>* bytes);
  double TrackerTime(double stream_time_s) const;

  EmulatorOptions options_;
  PoseSource source_;
  EmulatorStats stats_;
  std::vector<std::string> command_log_;
  std::mt19937_64 rng_;
  std::string line_;
  // Tracker state.
  Format format_ = Format::kAscii;
  Units units_ = Units::kInches;
  bool continuous_ = true;
  bool millisecond_timestamps_ = false;
  std::array<bool, kMaxStations> enabled_{};
  std::array<OutputList, kMaxStations> lists_{};
  double clock_base_s_ = 0.0;    // tracker time at clock_origin_s_
  double clock_origin_s_ = 0.0;  // stream time of the last MZ
  double now_s_ = 0.0;           // current stream time
  uint64_t cycle_ = 0;
  bool source_ended_ = false;
};

}  // namespace posecast::is900

#endif  // POSECAST_IS900_EMULATOR_H_
