#include "posecast/synth/calibration_recording.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <string>
#include <string_view>
#include <vector>

#include "absl/strings/str_format.h"
#include "posecast/core/file_io.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

constexpr char kMagic[] = "posecast-calibration-recording";
constexpr int kValuesPerSite = 8;
constexpr long long kMaxFrames = 10'000'000;

class LineReader {
 public:
  LineReader(std::string_view text, std::string_view source) : text_(text), source_(source) {}

  // Next line that is neither blank nor a comment; false at the end.
  bool Next() {
    while (pos_ < text_.size()) {
      size_t end = text_.find('\n', pos_);
      if (end == std::string_view::npos) end = text_.size();
      std::string_view line = text_.substr(pos_, end - pos_);
      pos_ = end + 1;
      ++line_number_;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      tokens_.clear();
      size_t i = 0;
      while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
        const size_t start = i;
        while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
        if (i > start) tokens_.push_back(line.substr(start, i - start));
      }
      if (tokens_.empty() || tokens_[0].front() == '#') continue;
      return true;
    }
    ++line_number_;
    tokens_.clear();
    return false;
  }
  const std::vector<std::string_view>& tokens() const { return tokens_; }
  absl::Status Error(std::string_view what) const {
    return absl::InvalidArgumentError(StrCat(source_, ":", line_number_, ": ", what));
  }

 private:
  std::string_view text_;
  std::string_view source_;
  size_t pos_ = 0;
  int line_number_ = 0;
  std::vector<std::string_view> tokens_;
};

bool ParseFinite(std::string_view token, double* value) {
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, *value);
  return ec == std::errc() && ptr == end && std::isfinite(*value);
}

bool ParseCount(std::string_view token, long long* value) {
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

std::string Shorten(std::string_view token) {
  return StrCat("'", token.substr(0, 40), token.size() > 40 ? "...'" : "'");
}

double Median(std::vector<double>* values) {
  if (values->empty()) return 0.0;
  auto mid = values->begin() + values->size() / 2;
  std::nth_element(values->begin(), mid, values->end());
  double m = *mid;
  if (values->size() % 2 == 0) m = 0.5 * (m + *std::max_element(values->begin(), mid));
  return m;
}

Eigen::Vector3d MedianPosition(const std::vector<Eigen::Vector3d>& samples) {
  Eigen::Vector3d m;
  std::vector<double> c(samples.size());
  for (int axis = 0; axis < 3; ++axis) {
    for (size_t i = 0; i < samples.size(); ++i) c[i] = samples[i][axis];
    m[axis] = Median(&c);
  }
  return m;
}

// Median distance of the samples from their coordinate-wise median.
double PositionSpread(const std::vector<Eigen::Vector3d>& samples) {
  const Eigen::Vector3d m = MedianPosition(samples);
  std::vector<double> d(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) d[i] = (samples[i] - m).norm();
  return Median(&d);
}

double OrientationSpreadRad(const std::vector<Eigen::Quaterniond>& samples) {
  const Eigen::Quaterniond mean = MeanOrientation(samples);
  std::vector<double> d(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) d[i] = GeodesicAngle(samples[i], mean);
  return Median(&d);
}

}  // namespace

std::string WriteCalibrationRecording(const CalibrationRecording& recording) {
  std::string out = StrCat(kMagic, " 1\n");
  absl::StrAppendFormat(&out, "fps %.17g\nsites", recording.fps);
  for (SensorSite site : kAllSensorSites) StrAppend(&out, " ", SensorSiteName(site));
  StrAppend(&out, "\nframes ", recording.frames.size(), "\n");
  for (const SensorFrame& frame : recording.frames) {
    absl::StrAppendFormat(&out, "%.9g", frame.time_s);
    for (const SiteReading& r : frame.sites) {
      const Eigen::Quaterniond q = r.orientation;
      absl::StrAppendFormat(&out, "  %.9g %.9g %.9g %.9g %.9g %.9g %.9g %d", r.position_m.x(),
                            r.position_m.y(), r.position_m.z(), q.w(), q.x(), q.y(), q.z(),
                            (r.position_valid ? 1 : 0) | (r.orientation_valid ? 2 : 0));
    }
    out.push_back('\n');
  }
  return out;
}

absl::StatusOr<CalibrationRecording> ParseCalibrationRecording(std::string_view text,
                                                               std::string_view source) {
  LineReader reader(text, source);
  if (!reader.Next() || reader.tokens().size() != 2 || reader.tokens()[0] != kMagic ||
      reader.tokens()[1] != "1") {
    return reader.Error(StrCat("expected '", kMagic, " 1'"));
  }
  CalibrationRecording recording;
  if (!reader.Next() || reader.tokens().size() != 2 || reader.tokens()[0] != "fps" ||
      !ParseFinite(reader.tokens()[1], &recording.fps) || !(recording.fps > 0.0)) {
    return reader.Error("expected 'fps' followed by a positive frame rate");
  }
  if (!reader.Next() || reader.tokens().size() != kNumSensorSites + 1 ||
      reader.tokens()[0] != "sites") {
    return reader.Error(
        StrCat("expected 'sites' followed by the ", kNumSensorSites, " site names"));
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (reader.tokens()[1 + s] != SensorSiteName(kAllSensorSites[s])) {
      return reader.Error(StrCat("expected site ", s + 1, " to be '",
                                 SensorSiteName(kAllSensorSites[s]), "', got ",
                                 Shorten(reader.tokens()[1 + s])));
    }
  }
  long long count = 0;
  if (!reader.Next() || reader.tokens().size() != 2 || reader.tokens()[0] != "frames" ||
      !ParseCount(reader.tokens()[1], &count) || count < 0 || count > kMaxFrames) {
    return reader.Error(
        StrCat("expected 'frames' followed by a frame count (0 to ", kMaxFrames, ")"));
  }
  recording.frames.reserve(static_cast<size_t>(std::min<long long>(count, 100000)));
  constexpr size_t kTokens = 1 + kNumSensorSites * kValuesPerSite;
  double previous_time = -std::numeric_limits<double>::infinity();
  for (long long f = 0; f < count; ++f) {
    if (!reader.Next()) {
      return reader.Error(
          StrCat("expected frame ", f + 1, " of ", count, ", got the end of the file"));
    }
    const std::vector<std::string_view>& t = reader.tokens();
    if (t.size() != kTokens) {
      return reader.Error(StrCat("expected ", kTokens,
                                 " values (time, then per site px py pz qw qx qy qz flags), got ",
                                 t.size()));
    }
    SensorFrame frame;
    if (!ParseFinite(t[0], &frame.time_s)) {
      return reader.Error(StrCat("expected a time in seconds, got ", Shorten(t[0])));
    }
    if (!(frame.time_s > previous_time)) {
      return reader.Error("expected frame times to increase");
    }
    previous_time = frame.time_s;
    for (int s = 0; s < kNumSensorSites; ++s) {
      double v[7];
      for (int k = 0; k < 7; ++k) {
        const std::string_view token = t[1 + s * kValuesPerSite + k];
        if (!ParseFinite(token, &v[k])) {
          return reader.Error(StrCat("expected a finite number for site '",
                                     SensorSiteName(kAllSensorSites[s]), "', got ",
                                     Shorten(token)));
        }
      }
      long long flags = 0;
      const std::string_view flag_token = t[1 + s * kValuesPerSite + 7];
      if (!ParseCount(flag_token, &flags) || flags < 0 || flags > 3) {
        return reader.Error(StrCat("expected validity flags 0-3 for site '",
                                   SensorSiteName(kAllSensorSites[s]), "', got ",
                                   Shorten(flag_token)));
      }
      SiteReading& r = frame.sites[s];
      r.position_m = Eigen::Vector3d(v[0], v[1], v[2]);
      Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
      if (std::abs(q.norm() - 1.0) > kUnitQuaternionTolerance) {
        return reader.Error(StrCat("expected a unit quaternion for site '",
                                   SensorSiteName(kAllSensorSites[s]), "', got one of norm ",
                                   q.norm()));
      }
      r.orientation = q.normalized();
      r.position_valid = (flags & 1) != 0;
      r.orientation_valid = (flags & 2) != 0;
    }
    recording.frames.push_back(frame);
  }
  if (reader.Next())
    return reader.Error(StrCat("expected the end of the file after ", count, " frames"));
  return recording;
}

absl::StatusOr<CalibrationRecording> ReadCalibrationRecording(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  return ParseCalibrationRecording(*bytes, path);
}

absl::Status SaveCalibrationRecording(const std::string& path,
                                      const CalibrationRecording& recording) {
  return WriteFileBytes(path, WriteCalibrationRecording(recording));
}

Eigen::Vector3d RobustMeanPosition(const std::vector<Eigen::Vector3d>& samples, int* rejected) {
  if (rejected != nullptr) *rejected = 0;
  if (samples.empty()) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d median = MedianPosition(samples);
  std::vector<double> d(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) d[i] = (samples[i] - median).norm();
  std::vector<double> sorted = d;
  // Noise of a few millimetres never justifies rejecting closer samples than 1 cm.
  constexpr double kFloorM = 0.01;
  const double limit = std::max(3.0 * Median(&sorted), kFloorM);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int kept = 0;
  for (size_t i = 0; i < samples.size(); ++i) {
    if (d[i] <= limit) {
      sum += samples[i];
      ++kept;
    }
  }
  if (rejected != nullptr) *rejected = static_cast<int>(samples.size()) - kept;
  return kept > 0 ? Eigen::Vector3d(sum / kept) : median;
}

Eigen::Quaterniond MeanOrientation(const std::vector<Eigen::Quaterniond>& samples) {
  if (samples.empty()) return Eigen::Quaterniond::Identity();
  Eigen::Vector4d sum = Eigen::Vector4d::Zero();
  const Eigen::Vector4d reference = samples[0].coeffs();
  for (const Eigen::Quaterniond& q : samples) {
    const Eigen::Vector4d c = q.coeffs();
    sum += c.dot(reference) < 0.0 ? Eigen::Vector4d(-c) : c;
  }
  if (sum.norm() < 1e-12) return samples[0];
  return Eigen::Quaterniond(Eigen::Vector4d(sum.normalized()));
}

absl::StatusOr<std::vector<HeldStretch>> DetectHolds(const CalibrationRecording& recording,
                                                     const HoldDetectionOptions& options) {
  if (!(recording.fps > 0.0) || !std::isfinite(recording.fps)) {
    return absl::InvalidArgumentError("hold detection: expected a positive recording fps");
  }
  if (!(options.window_s > 0.0) || !(options.max_position_spread_m > 0.0) ||
      !(options.max_orientation_spread_deg > 0.0) || !(options.min_hold_s > 0.0) ||
      !(options.trim_s >= 0.0) ||
      !(options.min_valid_fraction >= 0.0 && options.min_valid_fraction <= 1.0)) {
    return absl::InvalidArgumentError(
        "hold detection: expected positive window, spreads and minimum hold, a non-negative "
        "trim and a valid fraction in [0, 1]");
  }
  const int n = static_cast<int>(recording.frames.size());
  const int half = std::max(1, static_cast<int>(std::lround(options.window_s * recording.fps / 2)));
  const double max_ori_rad = DegToRad(options.max_orientation_spread_deg);
  std::vector<bool> still(n, false);
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Quaterniond> orientations;
  for (int f = 0; f < n; ++f) {
    const int a = f - half, b = f + half;
    if (a < 0 || b >= n) continue;
    bool ok = true;
    int sites_seen = 0;
    for (int s = 0; s < kNumSensorSites && ok; ++s) {
      positions.clear();
      orientations.clear();
      for (int k = a; k <= b; ++k) {
        const SiteReading& r = recording.frames[k].sites[s];
        if (r.position_valid) positions.push_back(r.position_m);
        if (r.orientation_valid) orientations.push_back(r.orientation);
      }
      // A site that is (mostly) dropped out over the window cannot veto stillness.
      const size_t enough = static_cast<size_t>(b - a + 1) / 2;
      if (positions.size() >= enough) {
        ++sites_seen;
        if (PositionSpread(positions) > options.max_position_spread_m) ok = false;
      }
      if (ok && orientations.size() >= enough) {
        ++sites_seen;
        if (OrientationSpreadRad(orientations) > max_ori_rad) ok = false;
      }
    }
    still[f] = ok && sites_seen > 0;
  }

  std::vector<HeldStretch> holds;
  const int min_frames = static_cast<int>(std::ceil(options.min_hold_s * recording.fps));
  const int trim = static_cast<int>(std::lround(options.trim_s * recording.fps));
  int f = 0;
  while (f < n) {
    if (!still[f]) {
      ++f;
      continue;
    }
    int g = f;
    while (g + 1 < n && still[g + 1]) ++g;
    const int first = f + trim, last = g - trim;
    f = g + 1;
    if (last - first + 1 < min_frames) continue;
    HeldStretch hold;
    hold.first_frame = first;
    hold.last_frame = last;
    hold.start_s = recording.frames[first].time_s;
    hold.end_s = recording.frames[last].time_s;
    hold.average.time_s = 0.5 * (hold.start_s + hold.end_s);
    const int frames = last - first + 1;
    for (int s = 0; s < kNumSensorSites; ++s) {
      positions.clear();
      orientations.clear();
      for (int k = first; k <= last; ++k) {
        const SiteReading& r = recording.frames[k].sites[s];
        if (r.position_valid) positions.push_back(r.position_m);
        if (r.orientation_valid) orientations.push_back(r.orientation);
      }
      SiteReading& out = hold.average.sites[s];
      const double need = options.min_valid_fraction * frames;
      out.position_valid = !positions.empty() && positions.size() >= need;
      out.orientation_valid = !orientations.empty() && orientations.size() >= need;
      hold.position_samples[s] = static_cast<int>(positions.size());
      if (out.position_valid) {
        out.position_m = RobustMeanPosition(positions, &hold.position_outliers[s]);
      }
      if (out.orientation_valid) out.orientation = MeanOrientation(orientations);
    }
    holds.push_back(hold);
  }
  return holds;
}

}  // namespace posecast::synth
