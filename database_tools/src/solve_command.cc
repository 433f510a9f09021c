// posecast-db solve: a recording of sensor frames (a take's sensors.pcrec, a posecast-agent
// --record of a decoded source, or the raw bytes an IS-900 agent recorded, decoded again) → the
// poses posecast-server would synthesise from it, offline.
#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "calibration_body.h"
#include "command_line.h"
#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/procedural.h"
#include "posecast/core/recording.h"
#include "posecast/core/timeline.h"
#include "posecast/dbtools/commands.h"
#include "posecast/is900/recording_decoder.h"
#include "posecast/synth/synthesizer.h"

namespace posecast::dbtools {
namespace {

// The frame the server's validation would make of a recorded one (AcceptSiteReading: a site
// that is not tracking is invalid, orientations are normalised). False, with *why, where the
// server would reject it.
bool ToSensorFrame(const TrackedFrame& in, SensorFrame* out, std::string* why) {
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& r = in.sites[s];
    const bool tracking =
        in.status[s] != TrackerStatus::kNotTracking && in.status[s] != TrackerStatus::kDisconnected;
    const ReadingProblem problem =
        AcceptSiteReading(tracking, r.position_valid, r.position_m, r.orientation_valid,
                          r.orientation, &out->sites[s]);
    if (problem != ReadingProblem::kNone) {
      *why = DescribeReadingProblem(s, problem, r.orientation);
      return false;
    }
  }
  out->time_s = static_cast<double>(in.t_capture_ns) * 1e-9;
  return true;
}

}  // namespace

int RunSolve(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line(
      "solve",
      "Solves a recording of sensor frames offline, frame by frame with the synthesiser\n"
      "posecast-server runs for an actor: a take's sensors.pcrec (solve it again with a new\n"
      "calibration or database), or a posecast-agent --record file: the frames of a decoded\n"
      "source, or the raw bytes of an IS-900 source, decoded again as posecast-agent replay\n"
      "decodes them (frames stamped with the recorded arrival times). From a cold start, with\n"
      "every frame (none superseded), so the poses are those of a server with the same database\n"
      "and body that kept up.\n",
      "Example:\n"
      "  posecast-db solve --db cmu.pcdb --recording walk-1/sensors.pcrec \\\n"
      "      --calibration ann.json --bvh walk-1-again.bvh\n");
  CLI::App& app = line.app();
  std::string recording_path, bvh_path;
  std::optional<std::string> db_path, calibration, csv_path, map_path;
  bool mirror_db = false;
  app.add_option("--recording", recording_path, "the recording")->type_name("REC")->required();
  app.add_option("--bvh", bvh_path,
                 "the poses, on the body's skeleton, on the capture timeline as a\n"
                 "take's motion.bvh: frames missing from the recording (or left out)\n"
                 "are interpolated; Frame Time is the mean capture interval")
      ->type_name("OUT.bvh")
      ->required();
  app.add_option("--db", db_path,
                 "the motion database (default: the embedded procedural one, as\n"
                 "posecast-server without --db)")
      ->type_name("DB");
  app.add_option("--calibration", calibration,
                 "the actor's calibration file (a take's calibration.json,\n"
                 "ExportCalibration's, or posecast-db calibrate --json); default: the\n"
                 "database skeleton and the default sensor layout")
      ->type_name("FILE");
  app.add_flag("--mirror-db", mirror_db,
               "learn from the database's mirror images too (posecast-server\n--mirror-db)")
      ->disable_flag_override();
  app.add_option("--csv", csv_path,
                 "per frame solved: frame,capture_unix_ns,sites_missing,prior_only,\n"
                 "bvh_frame (its frame in OUT.bvh, from 0)")
      ->type_name("OUT.csv");
  app.add_option("--map", map_path,
                 "a raw IS-900 recording's station map (posecast-agent --map\n"
                 "format); default: the map stored in the recording")
      ->type_name("FILE");
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  absl::StatusOr<Recording> recording = ReadRecording(recording_path);
  if (!recording.ok()) return line.Failure(recording.status(), err);
  // The frames to solve: recorded as they are, or decoded from the raw bytes.
  std::vector<RecordedFrame> frames;
  if (recording->header.kind == RecordingKind::kRawBytes) {
    absl::StatusOr<is900::DecodedRecording> decoded =
        is900::DecodeRecording(*recording, map_path.value_or(""));
    if (!decoded.ok()) {
      return line.Failure(absl::StrCat(recording_path, ": ", decoded.status().message()), err);
    }
    frames = std::move(decoded->frames);
    if (frames.empty() && decoded->counters["records"] > 0) {
      return line.Failure(
          absl::StrCat(recording_path, ": none of its ", decoded->counters["records"],
                       " IS-900 records is from a station the station map wires to a "
                       "site (",
                       map_path ? "--map" : "the recording's map",
                       "); give the wiring with --map FILE"),
          err);
    }
    out << absl::StrFormat(
        "posecast-db solve: %s: %llu frames decoded from %llu raw IS-900 chunks (%llu records, "
        "%llu resyncs, %llu bytes skipped, %llu incomplete frames)\n",
        recording_path, static_cast<unsigned long long>(frames.size()),
        static_cast<unsigned long long>(decoded->counters["chunks"]),
        static_cast<unsigned long long>(decoded->counters["records"]),
        static_cast<unsigned long long>(decoded->counters["resyncs"]),
        static_cast<unsigned long long>(decoded->counters["bytes_skipped"]),
        static_cast<unsigned long long>(decoded->counters["incomplete_frames"]));
  } else {
    if (map_path) {
      return line.Failure(absl::StrCat(recording_path,
                                       ": --map applies to raw IS-900 recordings; this one holds "
                                       "decoded frames"),
                          err);
    }
    frames = std::move(recording->frames);
  }
  if (frames.empty()) {
    return line.Failure(absl::StrCat(recording_path, ": holds no frames"), err);
  }

  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<MotionDatabase> db =
      db_path ? MotionDatabase::Open(*db_path) : BuildDefaultDatabase();
  if (!db.ok()) return line.Failure(db.status(), err);
  absl::StatusOr<SensorLayout> default_layout = SensorLayout::DefaultFor(db->skeleton());
  if (!default_layout.ok()) return line.Failure(default_layout.status(), err);
  synth::SynthesisOptions options;
  options.windows.mirror = mirror_db;
  absl::StatusOr<std::shared_ptr<const synth::SynthesisModel>> model =
      synth::SynthesisModel::Build(*db, *default_layout, options);
  if (!model.ok()) return line.Failure(model.status(), err);
  synth::EvalBody body{db->skeleton(), *default_layout};
  if (calibration) {
    absl::StatusOr<synth::EvalBody> calibrated = ReadCalibratedBody(*calibration);
    if (!calibrated.ok()) return line.Failure(calibrated.status(), err);
    std::string difference;
    if (!db->skeleton().SameTopology(calibrated->skeleton, &difference)) {
      return line.Failure(
          absl::StrCat(*calibration, ": its skeleton does not match the database's: ", difference),
          err);
    }
    body = *std::move(calibrated);
  }
  absl::StatusOr<std::unique_ptr<synth::Synthesizer>> synthesizer =
      synth::Synthesizer::Create(*model, body.skeleton, body.layout);
  if (!synthesizer.ok()) return line.Failure(synthesizer.status(), err);
  const auto t1 = std::chrono::steady_clock::now();

  Motion motion{recording->header.metadata.count("take") ? recording->header.metadata.at("take")
                                                         : StemOf(recording_path),
                body.skeleton,
                0.0,
                {}};
  motion.poses.reserve(frames.size() * static_cast<size_t>(body.skeleton.num_dofs()));
  std::vector<double> pose(static_cast<size_t>(body.skeleton.num_dofs()), 0.0);
  std::string csv = "frame,capture_unix_ns,sites_missing,prior_only,bvh_frame\n";
  uint64_t rejected = 0, solved = 0;
  UniformTimeline timeline(body.skeleton);  // as a take's motion.bvh keeps the capture timeline
  SensorFrame frame;
  for (size_t i = 0; i < frames.size(); ++i) {
    const TrackedFrame& in = frames[i].frame;
    timeline.ObserveCapture(in.t_capture_ns);  // every recorded frame is the stream's clock
    std::string why;
    if (!ToSensorFrame(in, &frame, &why)) {
      ++rejected;
      err << "posecast-db solve: frame " << i + 1
          << " left out (the server would reject it): " << why << "\n";
      continue;
    }
    const synth::StepStats stats = (*synthesizer)->Step(frame, pose);
    const int64_t bvh_frame =
        timeline.Add(in.t_capture_ns, pose, [&](std::span<const double> dofs) {
          motion.poses.insert(motion.poses.end(), dofs.begin(), dofs.end());
        });
    int missing = 0;
    for (const SiteReading& r : frame.sites) {
      missing += r.position_valid || r.orientation_valid ? 0 : 1;
    }
    absl::StrAppend(&csv, i + 1, ",", in.t_capture_ns, ",", missing, ",", stats.prior_only ? 1 : 0,
                    ",", bvh_frame, "\n");
    ++solved;
  }
  const auto t2 = std::chrono::steady_clock::now();
  motion.fps = 1.0 / timeline.frame_time_s(1.0 / 60.0);
  if (absl::Status s = WriteFileBytes(bvh_path, WriteBvh(motion)); !s.ok()) {
    return line.Failure(s, err);
  }
  if (csv_path) {
    if (absl::Status s = WriteFileBytes(*csv_path, csv); !s.ok()) return line.Failure(s, err);
  }
  const double solve_s = std::chrono::duration<double>(t2 - t1).count();
  out << absl::StrFormat(
      "posecast-db solve: %llu frames solved (%llu left out%s) on %s in %.2f s (%.0f frames/s; "
      "model %.2f s) -> %s\n",
      static_cast<unsigned long long>(solved), static_cast<unsigned long long>(rejected),
      timeline.filled() > 0 || timeline.breaks() > 0
          ? absl::StrFormat("; %lld missing filled, %lld gaps over 10 s", timeline.filled(),
                            timeline.breaks())
          : std::string(),
      calibration ? "the calibrated body" : "the database skeleton", solve_s,
      solve_s > 0 ? static_cast<double>(solved) / solve_s : 0.0,
      std::chrono::duration<double>(t1 - t0).count(), bvh_path);
  return kExitOk;
}

}  // namespace posecast::dbtools
