// Streaming decoder for IS-900 data records (binary or ASCII), framed by each station's
// configured output list — never by CR LF, since float bytes may contain 0x0D 0x0A.
//
// Feed() accepts bytes as they arrive (any split, several records per read). A candidate record
// starts with '0', a configured station's character and a space; it is accepted when its
// separator items (space, CR LF) and, in ASCII mode, its numeric fields are well formed. On a bad
// header or a bad record the decoder advances one byte and resynchronises; bytes that may start a
// good record are never dropped. Per-byte work allocates nothing (the buffer is sized once in
// Create()).
//
// Units and frames of a StationRecord: position in metres in the tracker frame (X forward,
// Y right, Z down), converted from the configured tracker unit (inch/cm); orientation is the
// rotation station → tracker frame; Euler angles stay in degrees as sent; the tracker time is in
// seconds (tracker clock).
#ifndef POSECAST_IS900_DECODER_H_
#define POSECAST_IS900_DECODER_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/statusor.h"
#include "posecast/is900/protocol.h"

namespace posecast::is900 {

// A quaternion whose norm differs from 1 by more than this is flagged invalid; below it the
// quaternion is normalised (ASCII rounding to 4 decimals alone gives norms off by ~2e-4).
inline constexpr double kDefaultQuaternionNormTolerance = 0.05;

struct StationRecord {
  int station = 0;         // 1…12
  char status_byte = ' ';  // the header's third byte
  // Which items the record carried.
  bool has_position = false;
  bool has_euler = false;
  bool has_quaternion = false;
  bool has_timestamp = false;
  bool has_buttons = false;
  bool has_tracking_status = false;

  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();  // tracker frame, metres
  // Station → tracker frame; from the quaternion item, else from the Euler item.
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d euler_deg = Eigen::Vector3d::Zero();  // yaw, pitch, roll as sent
  double tracker_time_s = 0.0;
  uint8_t buttons = 0;
  int tracking_status = -1;  // 0…255 when has_tracking_status, else -1

  // Finite position, and tracking status (when present) ≥ DecoderConfig::min_tracking_status.
  bool position_valid = false;
  // Finite orientation with norm within the tolerance (then normalised). Inertial orientation
  // does not depend on the ultrasonic tracking status, so that status does not gate it.
  bool orientation_valid = false;
  bool orientation_renormalised = false;  // norm differed from 1 by more than 1e-6
  bool timestamp_valid = false;           // finite
};

struct DecoderConfig {
  Format format = Format::kBinary;
  Units units = Units::kCentimetres;
  // lists[n-1] is station n's output list; an empty list means station n is not expected and
  // its records are treated as noise.
  std::array<OutputList, kMaxStations> lists{};
  int min_tracking_status = 1;  // positions with a lower tracking status are invalid
  double quaternion_norm_tolerance = kDefaultQuaternionNormTolerance;
  double timestamp_scale_s = 1.0;  // seconds per timestamp unit as sent

  // Same list for every station in `stations`; fails on an invalid station or an empty list.
  static absl::StatusOr<DecoderConfig> ForStations(std::span<const int> stations,
                                                   const OutputList& list, Format format,
                                                   Units units);
};

struct DecoderStats {
  uint64_t bytes_in = 0;
  uint64_t bytes_skipped = 0;      // bytes advanced over while resynchronising
  uint64_t resyncs = 0;            // runs of skipped bytes (each ends at a good record)
  uint64_t bad_headers = 0;        // candidate positions rejected on the 3-byte header
  uint64_t bad_records = 0;        // good header, bad separator or ASCII field
  uint64_t records = 0;            // records decoded
  uint64_t invalid_positions = 0;  // records with position_valid false
  uint64_t invalid_orientations = 0;
  std::array<uint64_t, kMaxStations> records_by_station{};
};

class Decoder {
 public:
  // Fails when no station has an output list, or a setting is out of range.
  static absl::StatusOr<Decoder> Create(const DecoderConfig& config);

  // Decodes every complete record in the buffered bytes plus `bytes`, calling `on_record` for
  // each in stream order. An incomplete tail is kept for the next call.
  void Feed(std::span<const uint8_t> bytes,
            absl::FunctionRef<void(const StationRecord&)> on_record);
  // Bytes held for an incomplete record.
  size_t buffered() const { return size_; }
  // Drops buffered bytes (counted as skipped), e.g. after reconfiguring the tracker.
  void Reset();

  const DecoderConfig& config() const { return config_; }
  const DecoderStats& stats() const { return stats_; }
  // Longest record length over the configured stations.
  int max_record_length() const { return max_record_length_; }

 private:
  explicit Decoder(const DecoderConfig& config);
  // Decodes the record at `p` (length of its station's record, header already checked).
  // Returns false when a separator or field is malformed.
  bool DecodeRecord(const uint8_t* p, int station, StationRecord* out);
  void ProcessBuffer(absl::FunctionRef<void(const StationRecord&)> on_record);
  void Skip(size_t* pos);

  DecoderConfig config_;
  std::array<int, kMaxStations> lengths_{};
  int max_record_length_ = 0;
  double metres_per_unit_ = 0.01;
  std::vector<uint8_t> buffer_;
  size_t size_ = 0;
  bool skipping_ = false;
  DecoderStats stats_;
  StationRecord scratch_;
};

// Decodes one ASCII float field (exactly `width` characters: leading spaces, optional sign,
// digits with an optional decimal point, optional exponent). False when malformed.
bool ParseAsciiFloatField(std::string_view field, double* value);
// One ASCII integer field (leading spaces, digits 0…255).
bool ParseAsciiByteField(std::string_view field, int* value);

}  // namespace posecast::is900

#endif  // POSECAST_IS900_DECODER_H_
