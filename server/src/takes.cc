#include "posecast/server/takes.h"

#include <unistd.h>

#include <algorithm>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/time/time.h"
#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"
#include "posecast/core/recording.h"
#include "posecast/core/str_cat.h"
#include "posecast/core/timeline.h"
#include "spdlog/spdlog.h"

namespace posecast::server {
namespace {

namespace fs = std::filesystem;

constexpr char kBvh[] = "motion.bvh";
constexpr char kCsv[] = "frames.csv";
constexpr char kJson[] = "take.json";
constexpr char kCalibration[] = "calibration.json";
constexpr char kSensors[] = "sensors.pcrec";
constexpr char kCsvHeader[] =
    "sequence,capture_unix_ns,solved_unix_ns,sites_missing,prior_only,bvh_frame\n";
constexpr int kMaxTakeName = 64;
// The patched header fields: a count right-aligned in 10 characters, a frame time left-aligned
// in 16, so that the final values fit where the placeholders were.
constexpr char kFramesFormat[] = "%10llu";
constexpr char kFrameTimeFormat[] = "%-16.9f";
constexpr double kPlaceholderFrameTime = 1.0 / 60.0;

int64_t NowUnixNs() { return absl::ToUnixNanos(absl::Now()); }

std::string Json(const TakeInfo& info) {
  nlohmann::ordered_json doc = {{"format", "posecast-take"},
                                {"version", 1},
                                {"take", info.take},
                                {"actor", info.actor},
                                {"state", std::string(TakeStateName(info.state))},
                                {"started_unix_ns", info.started_unix_ns},
                                {"stopped_unix_ns", info.stopped_unix_ns},
                                {"frames", info.frames},
                                {"filled_frames", info.filled_frames},
                                {"timeline_breaks", info.timeline_breaks},
                                {"dropped", info.dropped},
                                {"frame_time_s", info.frame_time_s},
                                {"end_reason", info.end_reason},
                                {"calibrated", info.calibrated},
                                {"sensor_frames", info.sensor_frames},
                                {"sensor_frames_dropped", info.sensor_frames_dropped}};
  return doc.dump(2) + "\n";
}

absl::StatusOr<TakeInfo> ParseInfo(const std::string& text, const std::string& path) {
  nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!doc.is_object() || doc.value("format", "") != "posecast-take") {
    return absl::DataLossError(StrCat(path, ": not a posecast take file"));
  }
  TakeInfo info;
  try {
    info.take = doc.at("take").get<std::string>();
    info.actor = doc.at("actor").get<std::string>();
    const std::string state = doc.at("state").get<std::string>();
    info.state = state == "recording"  ? TakeState::kRecording
                 : state == "complete" ? TakeState::kComplete
                                       : TakeState::kInterrupted;
    info.started_unix_ns = doc.at("started_unix_ns").get<int64_t>();
    info.stopped_unix_ns = doc.at("stopped_unix_ns").get<int64_t>();
    info.frames = doc.at("frames").get<uint64_t>();
    info.filled_frames = doc.value("filled_frames", uint64_t{0});
    info.timeline_breaks = doc.value("timeline_breaks", uint64_t{0});
    info.dropped = doc.at("dropped").get<uint64_t>();
    info.frame_time_s = doc.at("frame_time_s").get<double>();
    info.end_reason = doc.at("end_reason").get<std::string>();
    info.calibrated = doc.at("calibrated").get<bool>();
    info.sensor_frames = doc.value("sensor_frames", uint64_t{0});
    info.sensor_frames_dropped = doc.value("sensor_frames_dropped", uint64_t{0});
  } catch (const nlohmann::json::exception& e) {
    return absl::DataLossError(StrCat(path, ": ", e.what()));
  }
  return info;
}

void ListFiles(const std::string& folder, TakeInfo* info) {
  info->files.clear();
  for (const char* name : {kBvh, kCsv, kSensors, kJson, kCalibration}) {
    std::error_code ec;
    const uintmax_t size = fs::file_size(fs::path(folder) / name, ec);
    if (!ec) info->files.push_back({name, static_cast<uint64_t>(size)});
  }
}

// Writes the patched header fields at their offsets.
absl::Status PatchHeader(std::FILE* file, long frames_at, long time_at, uint64_t frames,
                         double frame_time_s) {
  const std::string count = absl::StrFormat(kFramesFormat, static_cast<unsigned long long>(frames));
  const std::string time = absl::StrFormat(kFrameTimeFormat, frame_time_s);
  if (std::fseek(file, frames_at, SEEK_SET) != 0 ||
      std::fwrite(count.data(), 1, count.size(), file) != count.size() ||
      std::fseek(file, time_at, SEEK_SET) != 0 ||
      std::fwrite(time.data(), 1, time.size(), file) != time.size() || std::fflush(file) != 0 ||
      ::fsync(fileno(file)) != 0) {
    return absl::InternalError("cannot patch the BVH header");
  }
  return absl::OkStatus();
}

// The BVH frame time for `intervals` frame intervals over `elapsed_ns` of capture time.
double FrameTime(int64_t intervals, int64_t elapsed_ns) {
  if (intervals < 1 || elapsed_ns <= 0) return kPlaceholderFrameTime;
  return std::clamp(static_cast<double>(elapsed_ns) * 1e-9 / static_cast<double>(intervals), 1e-4,
                    1000.0);
}

// A frame the actor accepted, as the agent's recording holds it: the validity the server
// applied (a site's status says whether it tracked at all), times since the take's start.
RecordedFrame ToRecorded(const PendingFrame& frame, int64_t start_unix_ns) {
  RecordedFrame out;
  out.t_ns = std::max<int64_t>(0, frame.received_ns - start_unix_ns);
  out.frame.t_capture_ns = frame.capture_ns;
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& r = frame.frame.sites[s];
    out.frame.sites[s] = r;
    out.frame.status[s] =
        r.position_valid || r.orientation_valid ? TrackerStatus::kOk : TrackerStatus::kNotTracking;
  }
  return out;
}

}  // namespace

std::string_view TakeStateName(TakeState state) {
  switch (state) {
    case TakeState::kRecording:
      return "recording";
    case TakeState::kComplete:
      return "complete";
    case TakeState::kInterrupted:
      return "interrupted";
  }
  return "interrupted";
}

bool IsValidTakeName(std::string_view name) {
  if (name.empty() || name.size() > kMaxTakeName || name.front() == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '.' || c == '-';
  });
}

// One take being recorded: a PoseSink and a SensorTap of its actor, and a writer thread.
class TakeRecorder final : public PoseSink {
 public:
  TakeRecorder(std::string folder, TakeInfo info, const Skeleton& skeleton,
               std::shared_ptr<Actor> actor, const TakeStoreOptions& options)
      : folder_(std::move(folder)),
        info_(std::move(info)),
        writer_(skeleton),
        timeline_(skeleton),
        actor_(std::move(actor)),
        max_backlog_(options.max_backlog),
        metrics_(options.metrics),
        started_unix_ns_(info_.started_unix_ns),
        tap_(std::make_shared<Tap>(this)) {
    // Both ends of the frame queue hold max_backlog frames, so queueing never allocates.
    inputs_.reserve(max_backlog_);
    input_batch_.reserve(max_backlog_);
  }

  ~TakeRecorder() override {
    End("server shutdown");
    for (std::FILE* file : {bvh_, csv_, sensors_}) {
      if (file != nullptr) std::fclose(file);
    }
  }

  // Creates the files and starts writing; then the actor delivers to it.
  absl::Status Begin(const std::string& calibration_json) {
    const std::string bvh_path = (fs::path(folder_) / kBvh).string();
    const std::string csv_path = (fs::path(folder_) / kCsv).string();
    const std::string sensors_path = (fs::path(folder_) / kSensors).string();
    bvh_ = std::fopen(bvh_path.c_str(), "wb");
    csv_ = std::fopen(csv_path.c_str(), "wb");
    sensors_ = std::fopen(sensors_path.c_str(), "wb");
    if (bvh_ == nullptr || csv_ == nullptr || sensors_ == nullptr) {
      return absl::InternalError(
          StrCat("cannot create ", bvh_path, ", ", csv_path, " and ", sensors_path));
    }
    // Unbuffered: each batch is one write(2), so after a failed one the files can be cut back
    // to the last complete batch (nothing left in a stdio buffer to land later).
    for (std::FILE* file : {bvh_, csv_, sensors_}) std::setvbuf(file, nullptr, _IONBF, 0);
    RecordingHeader sensors_header;
    sensors_header.kind = RecordingKind::kFrames;
    sensors_header.start_unix_ns = info_.started_unix_ns;
    sensors_header.metadata = {
        {"source", "posecast-take"}, {"actor", info_.actor}, {"take", info_.take}};
    absl::StatusOr<std::string> sensors_head = EncodeRecordingHeader(sensors_header);
    if (!sensors_head.ok()) {
      return absl::InternalError(StrCat(sensors_path, ": ", sensors_head.status().message()));
    }
    if (std::fwrite(sensors_head->data(), 1, sensors_head->size(), sensors_) !=
        sensors_head->size()) {
      return absl::InternalError(StrCat("cannot write ", sensors_path));
    }
    sensors_bytes_ = static_cast<long>(sensors_head->size());
    std::string header = writer_.hierarchy() + "MOTION\nFrames: ";
    frames_at_ = static_cast<long>(header.size());
    header += absl::StrFormat(kFramesFormat, 0ull);
    header += "\nFrame Time: ";
    time_at_ = static_cast<long>(header.size());
    header += absl::StrFormat(kFrameTimeFormat, kPlaceholderFrameTime);
    header += "\n";
    if (std::fwrite(header.data(), 1, header.size(), bvh_) != header.size() ||
        std::fputs(kCsvHeader, csv_) < 0) {
      return absl::InternalError(StrCat("cannot write ", bvh_path));
    }
    bvh_bytes_ = static_cast<long>(header.size());
    csv_bytes_ = static_cast<long>(std::strlen(kCsvHeader));
    if (!calibration_json.empty()) {
      if (absl::Status s = WriteFileBytes((fs::path(folder_) / kCalibration).string(),
                                          calibration_json, WriteDurability::kSynced);
          !s.ok()) {
        return s;
      }
    }
    if (absl::Status s = SaveInfo(); !s.ok()) return s;
    if (metrics_ != nullptr) metrics_->takes_recording.Add(1);
    thread_ = std::thread([this] { Run(); });
    // The tap first: every pose recorded from here on has its frame in sensors.pcrec (unless a
    // frame queued before the take started is synthesised after it).
    actor_->AddTap(tap_);
    actor_->AddSubscriber(this);
    return absl::OkStatus();
  }

  void Offer(const std::shared_ptr<const SolvedFrame>& frame) override {
    Enqueue(queue_, frame, &TakeInfo::dropped, &ServiceMetrics::take_poses_dropped);
  }

  // The actor was deleted (or the server drains): write what is queued and end.
  void Drain(const absl::Status& status) override {
    Close(status.ok() ? "server shutdown" : std::string(status.message()));
  }
  bool wants_globals() const override { return false; }
  bool is_subscription() const override { return false; }

  // Detaches from the actor, writes everything queued and ends the take (idempotent).
  TakeInfo End(const std::string& reason) {
    actor_->RemoveSubscriber(this);
    actor_->RemoveTap(tap_.get());
    Close(reason);
    if (thread_.joinable()) thread_.join();
    return info();
  }

  TakeInfo info() const {
    TakeInfo copy;
    {
      std::lock_guard lock(mu_);  // Offer takes it on the synthesis worker: no I/O under it
      copy = info_;
    }
    ListFiles(folder_, &copy);
    return copy;
  }
  const std::string& actor() const { return actor_->name(); }
  bool ended() const {
    std::lock_guard lock(mu_);
    return info_.state != TakeState::kRecording;
  }

 private:
  // The actor's tap hands each accepted frame to the recorder (RemoveTap in End comes before
  // the recorder goes).
  class Tap final : public SensorTap {
   public:
    explicit Tap(TakeRecorder* recorder) : recorder_(recorder) {}
    void Add(const PendingFrame& frame) override { recorder_->OfferInput(frame); }

   private:
    TakeRecorder* const recorder_;
  };

  void OfferInput(const PendingFrame& frame) {
    Enqueue(inputs_, ToRecorded(frame, started_unix_ns_), &TakeInfo::sensor_frames_dropped,
            &ServiceMetrics::take_sensor_frames_dropped);
  }

  // Queues `item` for the writer unless the take is closing; beyond max_backlog_ it is dropped
  // and counted (in `dropped` of the take's info and in `counter`). Never blocks on I/O.
  template <typename Queue, typename Item>
  void Enqueue(Queue& queue, const Item& item, uint64_t TakeInfo::*dropped,
               Counter ServiceMetrics::*counter) {
    {
      std::lock_guard lock(mu_);
      if (closing_) return;
      if (queue.size() >= max_backlog_) {
        ++(info_.*dropped);
        if (metrics_ != nullptr) (metrics_->*counter).Add();
        return;
      }
      queue.push_back(item);
    }
    cv_.notify_one();
  }

  void Close(const std::string& reason) {
    {
      std::lock_guard lock(mu_);
      if (closing_) return;
      closing_ = true;
      close_reason_ = reason;
    }
    cv_.notify_one();
  }

  absl::Status SaveInfo() {
    TakeInfo snapshot;
    {
      std::lock_guard lock(mu_);
      snapshot = info_;
    }
    return WriteFileBytes((fs::path(folder_) / kJson).string(), Json(snapshot),
                          WriteDurability::kSynced);
  }

  void Run() {
    std::deque<std::shared_ptr<const SolvedFrame>> batch;
    std::string bvh_text, csv_text, sensors_text;
    while (true) {
      bool closing = false;
      {
        std::unique_lock lock(mu_);
        cv_.wait(lock, [&] { return closing_ || !queue_.empty() || !inputs_.empty(); });
        batch.swap(queue_);
        input_batch_.swap(inputs_);  // both keep their reserved capacity
        closing = closing_;
      }
      const uint64_t n = batch.size();
      const uint64_t inputs = input_batch_.size();
      uint64_t written = 0, inputs_written = 0;
      if ((n > 0 || inputs > 0) && !write_error_) {
        bvh_text.clear();
        csv_text.clear();
        sensors_text.clear();
        // Every accepted frame, superseded ones too, is the stream's clock: its period tells
        // which poses are missing, from the first one on.
        for (const RecordedFrame& f : input_batch_) {
          timeline_.ObserveCapture(f.frame.t_capture_ns);
        }
        for (const std::shared_ptr<const SolvedFrame>& frame : batch) {
          const v1::PoseFrame& pose = frame->base;
          // Missing poses get interpolated frames, so that the BVH keeps the capture timeline.
          const int64_t bvh_frame = timeline_.Add(
              frame->capture_ns,
              std::span<const double>(pose.dof_values().data(),
                                      static_cast<size_t>(pose.dof_values_size())),
              [&](std::span<const double> dofs) { writer_.AppendFrame(dofs, &bvh_text); });
          StrAppend(&csv_text, pose.sequence(), ",", frame->capture_ns, ",", frame->solved_ns, ",",
                    pose.status().sites_missing(), ",", pose.status().prior_only() ? 1 : 0, ",",
                    bvh_frame, "\n");
        }
        int64_t last_t = last_sensor_t_ns_;
        for (const RecordedFrame& f : input_batch_) {
          last_t = std::max(last_t, f.t_ns);  // two publishers may interleave by a hair
          AppendFrameRecord(last_t, f.frame, &sensors_text);
        }
        if (Write(bvh_, bvh_text) && Write(csv_, csv_text) && Write(sensors_, sensors_text)) {
          bvh_bytes_ += static_cast<long>(bvh_text.size());
          csv_bytes_ += static_cast<long>(csv_text.size());
          sensors_bytes_ += static_cast<long>(sensors_text.size());
          bvh_frames_ = timeline_.frames();
          frame_time_s_ = timeline_.frame_time_s(kPlaceholderFrameTime);
          last_sensor_t_ns_ = last_t;
          written = n;
          inputs_written = inputs;
        } else {
          // Disk full or failing: cut the files back to the last complete batch and stop.
          write_error_ = true;
          if (::ftruncate(fileno(bvh_), bvh_bytes_) != 0 ||
              ::ftruncate(fileno(csv_), csv_bytes_) != 0 ||
              ::ftruncate(fileno(sensors_), sensors_bytes_) != 0) {
            spdlog::error("take '{}': cannot cut its files back after a failed write", info_.take);
          }
          if (metrics_ != nullptr) metrics_->take_write_errors.Add();
        }
      }
      batch.clear();
      input_batch_.clear();
      if (metrics_ != nullptr) {
        metrics_->take_poses_written.Add(written);
        metrics_->take_poses_dropped.Add(n - written);
        metrics_->take_sensor_frames_written.Add(inputs_written);
        metrics_->take_sensor_frames_dropped.Add(inputs - inputs_written);
      }
      {
        std::lock_guard lock(mu_);
        info_.frames += written;
        info_.filled_frames = static_cast<uint64_t>(bvh_frames_) - info_.frames;
        info_.timeline_breaks = static_cast<uint64_t>(timeline_.breaks());
        info_.dropped += n - written;  // lost to a failed write: counted, never silent
        info_.sensor_frames += inputs_written;
        info_.sensor_frames_dropped += inputs - inputs_written;
        if (closing && queue_.empty() && inputs_.empty()) break;
      }
    }
    Finish();
  }

  static bool Write(std::FILE* file, const std::string& text) {
    return text.empty() || std::fwrite(text.data(), 1, text.size(), file) == text.size();
  }

  void Finish() {
    std::string reason;
    {
      std::lock_guard lock(mu_);
      reason = close_reason_;
      info_.frame_time_s = std::clamp(frame_time_s_, 1e-4, 1000.0);
    }
    actor_->EndRecording(info_.take);
    absl::Status patched = PatchHeader(bvh_, frames_at_, time_at_,
                                       static_cast<uint64_t>(bvh_frames_), info_.frame_time_s);
    if (patched.ok() && (std::fflush(csv_) != 0 || ::fsync(fileno(csv_)) != 0)) {
      patched = absl::InternalError("cannot sync frames.csv");
    }
    // The end record makes sensors.pcrec a complete recording (after a failed write too: the
    // file was cut back to its last complete batch).
    std::string end;
    AppendEndRecord(last_sensor_t_ns_, info_.sensor_frames, &end);
    if (!Write(sensors_, end) || ::fsync(fileno(sensors_)) != 0) {
      spdlog::error("take '{}': cannot end {}", info_.take, kSensors);
    }
    {
      std::lock_guard lock(mu_);
      info_.state = TakeState::kComplete;
      info_.stopped_unix_ns = NowUnixNs();
      info_.end_reason = reason;
      if (write_error_ || !patched.ok()) {
        info_.end_reason += write_error_ ? " (a write failed: the take is cut short)"
                                         : " (the BVH header could not be patched)";
      }
    }
    if (absl::Status s = SaveInfo(); !s.ok()) {
      spdlog::error("take '{}': {}", info_.take, std::string(s.message()));
    }
    if (metrics_ != nullptr) metrics_->takes_recording.Add(-1);
    spdlog::info("take '{}' of actor '{}' ended ({}): {} poses, {} dropped", info_.take,
                 info_.actor, info_.end_reason, info_.frames, info_.dropped);
  }

  const std::string folder_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  TakeInfo info_;  // under mu_
  std::deque<std::shared_ptr<const SolvedFrame>> queue_;
  std::vector<RecordedFrame> inputs_;  // reserved to max_backlog_
  bool closing_ = false;
  std::string close_reason_;
  // Writer thread only:
  BvhWriter writer_;
  UniformTimeline timeline_;
  int64_t bvh_frames_ = 0;  // the timeline's frames and frame time after the last complete batch
  double frame_time_s_ = kPlaceholderFrameTime;
  std::FILE* bvh_ = nullptr;
  std::FILE* csv_ = nullptr;
  long frames_at_ = 0;
  long time_at_ = 0;
  std::FILE* sensors_ = nullptr;
  long bvh_bytes_ = 0;  // the files' sizes after the last complete batch
  long csv_bytes_ = 0;
  long sensors_bytes_ = 0;
  int64_t last_sensor_t_ns_ = 0;
  std::vector<RecordedFrame> input_batch_;
  bool write_error_ = false;
  std::shared_ptr<Actor> actor_;
  const size_t max_backlog_;
  ServiceMetrics* const metrics_;
  const int64_t started_unix_ns_;
  const std::shared_ptr<Tap> tap_;
  std::thread thread_;
};

namespace {

// A take the server left "recording": keeps the complete BVH lines, patches the header from
// them and the CSV's capture times, and marks it interrupted.
void Repair(const std::string& folder, TakeInfo* info) {
  const std::string bvh_path = (fs::path(folder) / kBvh).string();
  absl::StatusOr<std::string> bvh = ReadFileBytes(bvh_path);
  uint64_t frames = 0;      // BVH lines
  uint64_t poses = 0;       // CSV rows of poses within them
  int64_t last_frame = -1;  // the BVH frame of the last of them
  if (bvh.ok()) {
    const size_t frames_label = bvh->find("\nFrames: ");
    const size_t time_label = bvh->find("\nFrame Time: ");
    const size_t data =
        time_label == std::string::npos ? std::string::npos : bvh->find('\n', time_label + 1);
    if (frames_label != std::string::npos && data != std::string::npos) {
      const size_t complete = bvh->rfind('\n') + 1;  // drop a half-written last line
      frames = static_cast<uint64_t>(std::count(bvh->begin() + static_cast<long>(data) + 1,
                                                bvh->begin() + static_cast<long>(complete), '\n'));
      std::error_code ec;
      fs::resize_file(bvh_path, complete, ec);
      // The capture times and BVH frames of the first and last pose within the kept lines.
      int64_t first = 0, last = 0, first_frame = 0;
      if (absl::StatusOr<std::string> csv = ReadFileBytes((fs::path(folder) / kCsv).string());
          csv.ok()) {
        uint64_t row = 0;
        for (absl::string_view line : absl::StrSplit(*csv, '\n', absl::SkipEmpty())) {
          if (row++ == 0) continue;
          const std::vector<absl::string_view> fields = absl::StrSplit(line, ',');
          // Takes of an earlier version have no bvh_frame column: a line per pose.
          int64_t capture = 0, frame = static_cast<int64_t>(poses);
          if (fields.size() < 5 || !absl::SimpleAtoi(fields[1], &capture) ||
              (fields.size() >= 6 && !absl::SimpleAtoi(fields[5], &frame)) || frame <= last_frame ||
              static_cast<uint64_t>(frame) >= frames) {
            break;  // a half-written row, or a pose whose BVH line was not written
          }
          if (poses++ == 0) {
            first = capture;
            first_frame = frame;
          }
          last = capture;
          last_frame = frame;
        }
      }
      info->frame_time_s = FrameTime(last_frame - first_frame, last - first);
      if (std::FILE* f = std::fopen(bvh_path.c_str(), "r+b")) {
        PatchHeader(f, static_cast<long>(frames_label + 9), static_cast<long>(time_label + 13),
                    frames, info->frame_time_s)
            .IgnoreError();
        std::fclose(f);
      }
    }
  }
  // Lines after the last pose's (written before the crash reached the CSV) are poses too.
  const uint64_t filled = static_cast<uint64_t>(last_frame + 1) - poses;  // frames increase
  info->frames = frames - filled;
  info->filled_frames = filled;
  info->sensor_frames = 0;
  const std::string sensors_path = (fs::path(folder) / kSensors).string();
  if (fs::exists(sensors_path)) {
    absl::StatusOr<RecordingRepair> repair = RepairRecording(sensors_path);
    if (repair.ok()) {
      info->sensor_frames = repair->records;
    } else {
      spdlog::warn("take '{}': {}", info->take, std::string(repair.status().message()));
    }
  }
  info->state = TakeState::kInterrupted;
  info->end_reason = StrCat("the server stopped while recording (", info->frames, " poses and ",
                            info->sensor_frames, " sensor frames kept)");
  WriteFileBytes((fs::path(folder) / kJson).string(), Json(*info), WriteDurability::kSynced)
      .IgnoreError();
  spdlog::warn("take '{}' was interrupted: {}", info->take, info->end_reason);
}

}  // namespace

TakeStore::TakeStore(std::string dir, TakeStoreOptions options)
    : dir_(std::move(dir)), options_(options) {}

TakeStore::~TakeStore() { StopAll("server shutdown"); }

absl::StatusOr<std::unique_ptr<TakeStore>> TakeStore::Open(const std::string& dir,
                                                           TakeStoreOptions options) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    return absl::FailedPreconditionError(
        StrCat("--takes-dir ", dir, ": cannot create the folder", ec ? ": " + ec.message() : ""));
  }
  const std::string probe = (fs::path(dir) / ".posecast-probe").string();
  if (absl::Status s = WriteFileBytes(probe, "probe"); !s.ok()) {
    return absl::FailedPreconditionError(
        StrCat("--takes-dir ", dir, ": not writable: ", s.message()));
  }
  fs::remove(probe, ec);
  auto store = std::unique_ptr<TakeStore>(new TakeStore(dir, options));
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, ec)) {
    if (!entry.is_directory()) continue;
    const std::string name = entry.path().filename().string();
    absl::StatusOr<TakeInfo> info = store->ReadInfo(name);
    if (info.ok() && info->state == TakeState::kRecording) {
      Repair(entry.path().string(), &*info);
    }
  }
  return store;
}

absl::StatusOr<TakeInfo> TakeStore::ReadInfo(const std::string& take) const {
  if (!IsValidTakeName(take)) return absl::NotFoundError(StrCat("no take named '", take, "'"));
  const std::string folder = (fs::path(dir_) / take).string();
  const std::string path = (fs::path(folder) / kJson).string();
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return absl::NotFoundError(StrCat("no take named '", take, "'"));
  absl::StatusOr<TakeInfo> info = ParseInfo(*text, path);
  if (info.ok()) ListFiles(folder, &*info);
  return info;
}

absl::StatusOr<TakeInfo> TakeStore::Start(const std::shared_ptr<Actor>& actor,
                                          const Skeleton& uncalibrated, const std::string& name) {
  std::lock_guard lock(mu_);
  for (auto it = running_.begin(); it != running_.end();) {
    if (it->second->ended()) {  // ended by itself (its actor was deleted): let it go
      it->second->End("");
      it = running_.erase(it);
      continue;
    }
    if (it->second->actor() == actor->name()) {
      return absl::AlreadyExistsError(
          StrCat("actor '", actor->name(), "' is being recorded already (take '", it->first, "')"));
    }
    ++it;
  }
  std::string take = name;
  if (take.empty()) {
    const std::string stamp = absl::FormatTime("%Y%m%dT%H%M%SZ", absl::Now(), absl::UTCTimeZone());
    take = StrCat(actor->name(), "_", stamp);
    for (int k = 2; fs::exists(fs::path(dir_) / take); ++k) {
      take = StrCat(actor->name(), "_", stamp, "_", k);
    }
  }
  if (!IsValidTakeName(take)) {
    return absl::InvalidArgumentError(StrCat("take name '", take, "': 1-", kMaxTakeName,
                                             " characters from [A-Za-z0-9_.-], not starting "
                                             "with '.'"));
  }
  const fs::path folder = fs::path(dir_) / take;
  std::error_code ec;
  if (fs::exists(folder, ec)) {
    return absl::AlreadyExistsError(StrCat("take '", take, "' exists already"));
  }
  if (!fs::create_directory(folder, ec)) {
    return absl::InternalError(StrCat("cannot create ", folder.string(), ": ", ec.message()));
  }
  // From here the actor's body cannot change until the take ends: the BVH is on this one.
  const std::shared_ptr<const ActorBody> body = actor->BeginRecording(take);
  TakeInfo info;
  info.take = take;
  info.actor = actor->name();
  info.started_unix_ns = NowUnixNs();
  info.calibrated = body != nullptr;
  auto recorder = std::make_unique<TakeRecorder>(
      folder.string(), info, body ? body->skeleton : uncalibrated, actor, options_);
  if (absl::Status s = recorder->Begin(body ? body->file_text : std::string()); !s.ok()) {
    recorder.reset();
    actor->EndRecording(take);
    fs::remove_all(folder, ec);
    return s;
  }
  spdlog::info("take '{}' of actor '{}' started", take, actor->name());
  TakeInfo started = recorder->info();
  running_[take] = std::move(recorder);
  return started;
}

absl::StatusOr<TakeInfo> TakeStore::Stop(const std::string& take) {
  std::unique_ptr<TakeRecorder> recorder;
  {
    std::lock_guard lock(mu_);
    auto it = running_.find(take);
    if (it == running_.end()) return ReadInfo(take);  // ended before (or never existed)
    recorder = std::move(it->second);
    running_.erase(it);
  }
  recorder->End("stopped");
  recorder.reset();
  return ReadInfo(take);
}

absl::StatusOr<TakeInfo> TakeStore::Get(const std::string& take) const {
  {
    std::lock_guard lock(mu_);
    if (auto it = running_.find(take); it != running_.end()) return it->second->info();
  }
  return ReadInfo(take);
}

std::vector<TakeInfo> TakeStore::List(const std::string& actor) const {
  std::vector<TakeInfo> takes;
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir_, ec)) {
    if (!entry.is_directory()) continue;
    absl::StatusOr<TakeInfo> info = Get(entry.path().filename().string());
    if (info.ok() && (actor.empty() || info->actor == actor)) takes.push_back(*std::move(info));
  }
  std::sort(takes.begin(), takes.end(), [](const TakeInfo& a, const TakeInfo& b) {
    return a.started_unix_ns != b.started_unix_ns ? a.started_unix_ns > b.started_unix_ns
                                                  : a.take < b.take;
  });
  return takes;
}

absl::StatusOr<std::string> TakeStore::FilePath(const std::string& take,
                                                const std::string& file) const {
  if (!IsValidTakeName(take)) return absl::NotFoundError(StrCat("no take named '", take, "'"));
  absl::StatusOr<TakeInfo> info = Get(take);
  if (!info.ok()) return info.status();
  if (info->state == TakeState::kRecording) {
    return absl::FailedPreconditionError(
        StrCat("take '", take, "' is still recording; stop it first"));
  }
  for (const TakeFileInfo& f : info->files) {
    if (f.name == file) return (fs::path(dir_) / take / file).string();
  }
  std::string names;
  for (const TakeFileInfo& f : info->files) StrAppend(&names, names.empty() ? "" : ", ", f.name);
  return absl::NotFoundError(
      StrCat("take '", take, "' has no file '", file, "' (it has ", names, ")"));
}

absl::StatusOr<TakeInfo> TakeStore::Delete(const std::string& take) {
  std::lock_guard lock(mu_);
  if (auto it = running_.find(take); it != running_.end()) {
    if (!it->second->ended()) {
      return absl::FailedPreconditionError(
          StrCat("take '", take, "' is still recording; stop it first"));
    }
    it->second->End("");
    running_.erase(it);
  }
  absl::StatusOr<TakeInfo> info = ReadInfo(take);
  if (!info.ok()) return info.status();
  std::error_code ec;
  fs::remove_all(fs::path(dir_) / take, ec);
  if (ec) {
    return absl::InternalError(StrCat("take '", take, "' not deleted: ", ec.message()));
  }
  spdlog::info("take '{}' of actor '{}' deleted", take, info->actor);
  return info;
}

void TakeStore::StopAll(const std::string& reason) {
  std::map<std::string, std::unique_ptr<TakeRecorder>> running;
  {
    std::lock_guard lock(mu_);
    running.swap(running_);
  }
  for (auto& [take, recorder] : running) recorder->End(reason);
}

}  // namespace posecast::server
