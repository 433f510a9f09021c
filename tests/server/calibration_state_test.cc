// posecast-server --state-dir against the real process: a calibration applied through the RPCs
// is written to the state directory and given back to the actor by the next server process
// (GetSkeleton, synthesis), a file made by `posecast-db calibrate` is picked up too, bad files are
// reported (log and posecast_calibration_state_errors_total) without stopping the server, and a
// calibration that cannot be saved says so in its result; ResetCalibration forgets one;
// ImportCalibration / ExportCalibration move a calibration file into and out of a running server.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <future>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_file.h"
#include "posecast/synth/skeleton_model.h"
#include "tests/server/calibration_test_util.h"
#include "tests/server/server_process.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Not;

constexpr auto kFramePeriod = std::chrono::milliseconds(10);  // 2.5 × real time at 40 Hz
constexpr double kExactM = 1e-9;  // lengths and offsets survive the file to the last digits

grpc::Status CreateActor(v1::PoseCast::Stub* stub, const std::string& name) {
  return CreateActorRpc(stub, name);
}

// Streams a simulated session for `actor` and finishes it with apply.
struct LiveSession {
  LiveCaptures captures;
  grpc::Status finished;
  v1::CalibrationResult result;
  std::vector<v1::SensorFrame> frames;
};
LiveSession CalibrateLive(v1::PoseCast::Stub* stub, const std::string& actor, uint32_t seed) {
  LiveSession out;
  absl::StatusOr<SimulatedStream> stream = SimulateCalibrationStream(actor, seed);
  if (!stream.ok()) {
    out.finished = grpc::Status(grpc::StatusCode::INTERNAL, std::string(stream.status().message()));
    return out;
  }
  out.frames = stream->frames;
  v1::StartCalibrationResponse started;
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::StartCalibrationRequest request;
    request.set_actor(actor);
    out.finished = stub->StartCalibration(&context, request, &started);
    if (!out.finished.ok()) return out;
  }
  out.captures = CaptureLive(stub, started.session_id(), out.frames, kFramePeriod);
  if (!out.captures.status.ok()) {
    out.finished = out.captures.status;
    return out;
  }
  grpc::ClientContext context;
  Prepare(&context, "", std::chrono::seconds(60));
  v1::FinishCalibrationRequest request;
  request.set_session_id(started.session_id());
  request.set_apply(true);
  out.finished = stub->FinishCalibration(&context, request, &out.result);
  return out;
}

std::map<std::string, double> JointLengths(const v1::SkeletonInfo& info) {
  std::map<std::string, double> lengths;
  for (const v1::Joint& j : info.joints()) lengths[j.name()] = j.bone_length_m();
  return lengths;
}

void ExpectSameBody(const v1::SkeletonInfo& got, const v1::SkeletonInfo& want,
                    const std::string& what) {
  EXPECT_TRUE(got.calibration().calibrated()) << what;
  const std::map<std::string, double> a = JointLengths(got), b = JointLengths(want);
  ASSERT_EQ(a.size(), b.size()) << what;
  for (const auto& [name, length] : b) EXPECT_NEAR(a.at(name), length, kExactM) << what << name;
  ASSERT_EQ(got.sensor_layout().sites_size(), want.sensor_layout().sites_size()) << what;
  for (int s = 0; s < want.sensor_layout().sites_size(); ++s) {
    const v1::Transform& x = got.sensor_layout().sites(s).offset();
    const v1::Transform& y = want.sensor_layout().sites(s).offset();
    EXPECT_EQ(got.sensor_layout().sites(s).joint(), want.sensor_layout().sites(s).joint());
    EXPECT_NEAR(x.translation_m().x(), y.translation_m().x(), kExactM) << what << s;
    EXPECT_NEAR(x.translation_m().y(), y.translation_m().y(), kExactM) << what << s;
    EXPECT_NEAR(x.translation_m().z(), y.translation_m().z(), kExactM) << what << s;
    EXPECT_NEAR(std::abs(x.rotation().w() * y.rotation().w() + x.rotation().x() * y.rotation().x() +
                         x.rotation().y() * y.rotation().y() + x.rotation().z() * y.rotation().z()),
                1.0, 1e-12)
        << what << s;
  }
}

grpc::Status Import(v1::PoseCast::Stub* stub, const std::string& actor, const std::string& text,
                    v1::ImportCalibrationResponse* response) {
  return ImportCalibrationRpc(stub, actor, text, response);
}

grpc::Status Export(v1::PoseCast::Stub* stub, const std::string& actor,
                    v1::ExportCalibrationResponse* response) {
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::ExportCalibrationRequest request;
  request.set_actor(actor);
  return stub->ExportCalibration(&context, request, response);
}

TEST(CalibrationStateTest, AppliedCalibrationsSurviveARestart) {
  TempDir dir;
  ASSERT_TRUE(SaveProceduralSkeletonModel(dir.File("model.skm")).ok());
  const std::string state = dir.File("state");
  const std::string calibrations = state + "/calibrations";
  const std::vector<std::string> args = {
      "--skeleton-model", dir.File("model.skm"), "--workers", "1", "--state-dir", state};

  v1::SkeletonInfo alice_before;
  {
    ServerProcess server(args);
    ASSERT_TRUE(server.started());
    ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
        << server.log();
    ASSERT_TRUE(std::filesystem::is_directory(calibrations));
    auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
    ASSERT_TRUE(CreateActor(stub.get(), "alice").ok());
    ASSERT_TRUE(CreateActor(stub.get(), "bob").ok());
    // bob's file cannot be written: a folder (not empty) stands where it would be renamed to.
    std::filesystem::create_directories(calibrations + "/bob.json/in-the-way");

    // Both actors calibrate at the same time, as two performers in one studio would.
    std::future<LiveSession> bob =
        std::async(std::launch::async, [&] { return CalibrateLive(stub.get(), "bob", 5); });
    const LiveSession alice = CalibrateLive(stub.get(), "alice", 3);
    const LiveSession bob_session = bob.get();
    ASSERT_TRUE(alice.finished.ok()) << alice.finished.error_message();
    ASSERT_TRUE(bob_session.finished.ok()) << bob_session.finished.error_message();
    EXPECT_TRUE(alice.result.applied());
    EXPECT_TRUE(bob_session.result.applied());
    EXPECT_THAT(alice.result.warnings(), Not(::testing::Contains(HasSubstr("not saved"))));
    EXPECT_THAT(bob_session.result.warnings(),
                ::testing::Contains(
                    HasSubstr("the calibration is applied but was not saved to the server's state "
                              "directory")));
    EXPECT_EQ(MetricValue(HttpGet(server.metrics_port(), "/metrics"),
                          "posecast_calibration_state_errors_total"),
              1);

    // alice's file is the calibration file posecast-db reads, naming her and the time.
    absl::StatusOr<synth::CalibratedBody> file =
        synth::ReadCalibrationFile(calibrations + "/alice.json");
    ASSERT_TRUE(file.ok()) << file.status();
    EXPECT_EQ(file->info.actor, "alice");
    ASSERT_TRUE(GetSkeletonInfo(stub.get(), "alice", &alice_before).ok());
    EXPECT_EQ(file->info.calibrated_unix_ns, alice_before.calibration().calibrated_ns());
    std::map<std::string, double> result_lengths;
    for (const v1::BoneLength& b : alice.result.bone_lengths()) {
      result_lengths[b.joint()] = b.length_m();
    }
    const std::vector<std::string> names = *synth::BoneNames(file->skeleton);
    const std::vector<double> lengths = *synth::BoneLengths(file->skeleton);
    ASSERT_EQ(names.size(), result_lengths.size());
    for (size_t b = 0; b < names.size(); ++b) {
      EXPECT_NEAR(lengths[b], result_lengths.at(names[b]), kExactM) << names[b];
    }
    EXPECT_EQ(server.Stop(), 0) << server.log();
  }

  // Before the restart: the obstacle goes; a file from `posecast-db calibrate` (no actor, no
  // time) for dave, a truncated file for carol and a file whose name is no actor name appear.
  std::filesystem::remove_all(calibrations + "/bob.json");
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(dir.File("model.skm"));
  ASSERT_TRUE(model.ok()) << model.status();
  absl::StatusOr<SimulatedStream> dave_stream = SimulateCalibrationStream("dave", 7);
  ASSERT_TRUE(dave_stream.ok()) << dave_stream.status();
  absl::StatusOr<synth::CalibrationResult> dave =
      synth::CalibrateRecording(*model, dave_stream->sim.recording);
  ASSERT_TRUE(dave.ok()) << dave.status();
  absl::StatusOr<std::string> dave_text = synth::CalibrationFileText(*dave, *model);
  ASSERT_TRUE(dave_text.ok()) << dave_text.status();
  WriteFile(calibrations + "/dave.json", *dave_text);
  WriteFile(calibrations + "/carol.json", "{\"format\": \"posecast-calibration\", ");
  WriteFile(calibrations + "/bad name!.json", *dave_text);
  WriteFile(calibrations + "/alice.json.tmp", "left by a crash");  // WriteFileBytes's temporary

  ServerProcess server(args);
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
      << server.log();
  auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
  v1::SkeletonInfo alice_after;
  ASSERT_TRUE(GetSkeletonInfo(stub.get(), "alice", &alice_after).ok());
  ExpectSameBody(alice_after, alice_before, "alice after the restart: ");
  EXPECT_EQ(alice_after.calibration().calibrated_ns(), alice_before.calibration().calibrated_ns());
  EXPECT_DOUBLE_EQ(alice_after.calibration().rms_position_error_m(),
                   alice_before.calibration().rms_position_error_m());

  v1::SkeletonInfo dave_info;
  ASSERT_TRUE(GetSkeletonInfo(stub.get(), "dave", &dave_info).ok());
  EXPECT_TRUE(dave_info.calibration().calibrated());
  EXPECT_GT(dave_info.calibration().calibrated_ns(), 0);  // the file's modification time
  // Its export names dave and that time although the dropped-in file named neither.
  v1::ExportCalibrationResponse dave_export;
  ASSERT_TRUE(Export(stub.get(), "dave", &dave_export).ok());
  absl::StatusOr<synth::CalibratedBody> dave_file =
      synth::ParseCalibrationFile(dave_export.calibration_json(), "dave export");
  ASSERT_TRUE(dave_file.ok()) << dave_file.status();
  EXPECT_EQ(dave_file->info.actor, "dave");
  EXPECT_EQ(dave_file->info.calibrated_unix_ns, dave_info.calibration().calibrated_ns());
  const std::map<std::string, double> dave_lengths = JointLengths(dave_info);
  for (size_t b = 0; b < dave->bone_names.size(); ++b) {
    EXPECT_NEAR(dave_lengths.at(dave->bone_names[b]), dave->bone_lengths_m[b], kExactM);
  }

  // Not restored, and said so; bob (never saved) and carol do not exist.
  for (const char* absent : {"bob", "carol"}) {
    v1::SkeletonInfo info;
    EXPECT_EQ(GetSkeletonInfo(stub.get(), absent, &info).error_code(), grpc::StatusCode::NOT_FOUND)
        << absent;
  }
  const std::string metrics = HttpGet(server.metrics_port(), "/metrics");
  EXPECT_EQ(MetricValue(metrics, "posecast_calibrations_restored_total"), 2);
  EXPECT_EQ(MetricValue(metrics, "posecast_calibration_state_errors_total"), 2);
  const std::string log = server.log();
  EXPECT_THAT(log, HasSubstr("calibration not restored: " + calibrations +
                             "/carol.json: not a JSON object; actor 'carol' stays uncalibrated"));
  EXPECT_THAT(log, HasSubstr("'bad name!' is not a valid actor name"));
  EXPECT_THAT(
      log, HasSubstr("actor 'alice': calibration restored from " + calibrations + "/alice.json"));

  // Synthesis uses the restored body: the femur of the poses is alice's calibrated femur.
  absl::StatusOr<SimulatedStream> walk = SimulateCalibrationStream("alice", 3);
  ASSERT_TRUE(walk.ok()) << walk.status();
  absl::StatusOr<double> femur =
      SynthesisedFemurLength(stub.get(), "alice", walk->frames, 1, kFramePeriod);
  ASSERT_TRUE(femur.ok()) << femur.status();
  EXPECT_NEAR(*femur, JointLengths(alice_before).at("lfemur"), 1e-6);

  // ResetCalibration forgets it: the database skeleton again, in GetSkeleton and in synthesis,
  // and the file is gone (a later restart would not bring it back).
  v1::SkeletonInfo reference;
  ASSERT_TRUE(GetSkeletonInfo(stub.get(), "", &reference).ok());
  auto reset = [&](const std::string& actor, v1::ResetCalibrationResponse* response) {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::ResetCalibrationRequest request;
    request.set_actor(actor);
    return stub->ResetCalibration(&context, request, response);
  };
  v1::ResetCalibrationResponse reset_response;
  ASSERT_TRUE(reset("alice", &reset_response).ok());
  EXPECT_TRUE(reset_response.was_calibrated());
  EXPECT_FALSE(std::filesystem::exists(calibrations + "/alice.json"));
  v1::SkeletonInfo alice_reset;
  ASSERT_TRUE(GetSkeletonInfo(stub.get(), "alice", &alice_reset).ok());
  EXPECT_FALSE(alice_reset.calibration().calibrated());
  EXPECT_EQ(JointLengths(alice_reset), JointLengths(reference));
  absl::StatusOr<double> reset_femur =
      SynthesisedFemurLength(stub.get(), "alice", walk->frames, 100, kFramePeriod);
  ASSERT_TRUE(reset_femur.ok()) << reset_femur.status();
  EXPECT_NEAR(*reset_femur, JointLengths(reference).at("lfemur"), 1e-6);
  ASSERT_TRUE(reset("alice", &reset_response).ok());
  EXPECT_FALSE(reset_response.was_calibrated());
  grpc::Status unknown = reset("nobody", &reset_response);
  EXPECT_EQ(unknown.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(unknown.error_message(), "no actor named 'nobody'");
  EXPECT_TRUE(std::filesystem::exists(calibrations + "/dave.json"));
}

// A calibration made offline (posecast-db calibrate's file) is imported into a running server
// that has no skeleton model of its own, drives synthesis from the next frame, is kept in the
// state directory and comes back after a restart; exported, it imports as another actor's body.
TEST(CalibrationStateTest, ImportAndExportMoveCalibrationsInAndOut) {
  TempDir dir;
  ASSERT_TRUE(SaveProceduralSkeletonModel(dir.File("model.skm")).ok());
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(dir.File("model.skm"));
  ASSERT_TRUE(model.ok()) << model.status();
  absl::StatusOr<OfflineCalibration> made = CalibrateOffline(*model, "erin", 11);
  ASSERT_TRUE(made.ok()) << made.status();
  const SimulatedStream* stream = &made->stream;
  const synth::CalibrationResult* offline = &made->result;
  const std::string* offline_text = &made->text;

  const std::string state = dir.File("state");
  const std::vector<std::string> args = {"--workers", "1", "--state-dir", state};  // no model
  v1::SkeletonInfo erin;
  std::string exported;
  {
    ServerProcess server(args);
    ASSERT_TRUE(server.started());
    ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
        << server.log();
    auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
    ASSERT_TRUE(CreateActor(stub.get(), "erin").ok());
    v1::ImportCalibrationResponse imported;
    v1::ExportCalibrationResponse export_response;

    // Refusals change nothing and say what is wrong.
    grpc::Status s = Export(stub.get(), "erin", &export_response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_EQ(s.error_message(), "actor 'erin' is not calibrated");
    s = Import(stub.get(), "nobody", *offline_text, &imported);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(s.error_message(), "no actor named 'nobody'");
    s = Import(stub.get(), "erin", offline_text->substr(0, 100), &imported);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(s.error_message(), "the imported calibration: not a JSON object");
    nlohmann::json edited = nlohmann::json::parse(*offline_text);
    edited["sensors"]["left_hand"]["rotation_wxyz"] = {1, 1, 0, 0};
    s = Import(stub.get(), "erin", edited.dump(), &imported);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(s.error_message(),
              "the imported calibration: sensors.left_hand.rotation_wxyz: not a unit quaternion");
    // Another topology: the toes renamed in the skeleton.
    edited = nlohmann::json::parse(*offline_text);
    std::string asf = edited["skeleton_asf"];
    for (size_t at = asf.find("ltoes"); at != std::string::npos; at = asf.find("ltoes", at)) {
      asf.replace(at, 5, "lclaw");
    }
    edited["skeleton_asf"] = asf;
    s = Import(stub.get(), "erin", edited.dump(), &imported);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_THAT(s.error_message(),
                HasSubstr("the imported calibration: its skeleton does not match the database's"));
    v1::SkeletonInfo info;
    ASSERT_TRUE(GetSkeletonInfo(stub.get(), "erin", &info).ok());
    EXPECT_FALSE(info.calibration().calibrated());
    EXPECT_FALSE(std::filesystem::exists(state + "/calibrations/erin.json"));

    // The offline file becomes erin's body.
    ASSERT_TRUE(Import(stub.get(), "erin", *offline_text, &imported).ok()) << server.log();
    EXPECT_FALSE(imported.was_calibrated());
    EXPECT_TRUE(imported.calibration().calibrated());
    EXPECT_THAT(imported.warnings(), ::testing::IsEmpty());
    ASSERT_TRUE(GetSkeletonInfo(stub.get(), "erin", &erin).ok());
    EXPECT_EQ(erin.calibration().calibrated_ns(), imported.calibration().calibrated_ns());
    EXPECT_DOUBLE_EQ(erin.calibration().rms_position_error_m(), 1e-3 * offline->rms_position_mm);
    const std::map<std::string, double> lengths = JointLengths(erin);
    for (size_t b = 0; b < offline->bone_names.size(); ++b) {
      EXPECT_NEAR(lengths.at(offline->bone_names[b]), offline->bone_lengths_m[b], kExactM)
          << offline->bone_names[b];
    }
    absl::StatusOr<double> femur =
        SynthesisedFemurLength(stub.get(), "erin", stream->frames, 1, kFramePeriod);
    ASSERT_TRUE(femur.ok()) << femur.status();
    EXPECT_NEAR(*femur, lengths.at("lfemur"), 1e-6);

    // Kept, stamped with erin and the time; exported as the same file.
    absl::StatusOr<synth::CalibratedBody> kept =
        synth::ReadCalibrationFile(state + "/calibrations/erin.json");
    ASSERT_TRUE(kept.ok()) << kept.status();
    EXPECT_EQ(kept->info.actor, "erin");
    EXPECT_EQ(kept->info.calibrated_unix_ns, erin.calibration().calibrated_ns());
    ASSERT_TRUE(Export(stub.get(), "erin", &export_response).ok());
    exported = export_response.calibration_json();
    EXPECT_EQ(exported, *ReadFileBytes(state + "/calibrations/erin.json"));
    EXPECT_EQ(export_response.calibration().calibrated_ns(), erin.calibration().calibrated_ns());
    // The fields the calibration wrote are all still there (residuals per pose, iterations).
    const nlohmann::json a = nlohmann::json::parse(exported),
                         b = nlohmann::json::parse(*offline_text);
    for (const auto& [key, value] : b.items()) EXPECT_EQ(a.at(key), value) << key;

    // Importing again replaces the calibration and says so.
    ASSERT_TRUE(Import(stub.get(), "erin", *offline_text, &imported).ok());
    EXPECT_TRUE(imported.was_calibrated());
    ASSERT_TRUE(GetSkeletonInfo(stub.get(), "erin", &erin).ok());
    EXPECT_EQ(erin.calibration().calibrated_ns(), imported.calibration().calibrated_ns());
    ASSERT_TRUE(Export(stub.get(), "erin", &export_response).ok());
    exported = export_response.calibration_json();
    EXPECT_EQ(server.Stop(), 0) << server.log();
    EXPECT_THAT(server.log(), HasSubstr("actor 'erin': calibration imported"));
  }

  // After a restart erin has the same body and time; the export imports as frank's body.
  ServerProcess server(args);
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
      << server.log();
  auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
  v1::SkeletonInfo erin_after;
  ASSERT_TRUE(GetSkeletonInfo(stub.get(), "erin", &erin_after).ok());
  ExpectSameBody(erin_after, erin, "erin after the restart: ");
  EXPECT_EQ(erin_after.calibration().calibrated_ns(), erin.calibration().calibrated_ns());
  ASSERT_TRUE(CreateActor(stub.get(), "frank").ok());
  // frank's file cannot be written at first (a folder in the way): applied, with the warning.
  const std::string frank_file = state + "/calibrations/frank.json";
  std::filesystem::create_directories(frank_file + "/in-the-way");
  v1::ImportCalibrationResponse imported;
  ASSERT_TRUE(Import(stub.get(), "frank", exported, &imported).ok());
  EXPECT_THAT(imported.warnings(),
              ElementsAre(HasSubstr("the calibration is applied but was not saved to the server's "
                                    "state directory")));
  EXPECT_TRUE(imported.calibration().calibrated());
  std::filesystem::remove_all(frank_file);
  ASSERT_TRUE(Import(stub.get(), "frank", exported, &imported).ok());
  EXPECT_TRUE(imported.was_calibrated());
  EXPECT_THAT(imported.warnings(), ::testing::IsEmpty());
  v1::SkeletonInfo frank;
  ASSERT_TRUE(GetSkeletonInfo(stub.get(), "frank", &frank).ok());
  ExpectSameBody(frank, erin, "frank: ");
  absl::StatusOr<synth::CalibratedBody> kept = synth::ReadCalibrationFile(frank_file);
  ASSERT_TRUE(kept.ok()) << kept.status();
  EXPECT_EQ(kept->info.actor, "frank");
  EXPECT_EQ(MetricValue(HttpGet(server.metrics_port(), "/metrics"),
                        "posecast_calibration_state_errors_total"),
            1);
}

// A take of a calibrated actor is written on its calibrated skeleton and keeps its calibration.
TEST(CalibrationStateTest, ATakeOfACalibratedActorIsOnItsCalibratedSkeleton) {
  TempDir dir;
  ASSERT_TRUE(SaveProceduralSkeletonModel(dir.File("model.skm")).ok());
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(dir.File("model.skm"));
  ASSERT_TRUE(model.ok()) << model.status();
  absl::StatusOr<OfflineCalibration> made = CalibrateOffline(*model, "gwen", 5);
  ASSERT_TRUE(made.ok()) << made.status();
  const std::string takes = dir.File("takes");
  ServerProcess server({"--workers", "1", "--takes-dir", takes});
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
      << server.log();
  auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
  ASSERT_TRUE(CreateActor(stub.get(), "gwen").ok());
  v1::ImportCalibrationResponse imported;
  ASSERT_TRUE(Import(stub.get(), "gwen", made->text, &imported).ok());
  v1::ExportCalibrationResponse exported;
  ASSERT_TRUE(Export(stub.get(), "gwen", &exported).ok());
  {
    grpc::ClientContext context;
    Prepare(&context, "", std::chrono::seconds(10));
    v1::StartTakeRequest request;
    request.set_actor("gwen");
    request.set_name("gwen-1");
    v1::TakeInfo started;
    ASSERT_TRUE(stub->StartTake(&context, request, &started).ok());
    EXPECT_TRUE(started.calibrated());
  }
  // While it records, gwen's calibration cannot change: the take holds one skeleton.
  const grpc::Status refused_import = Import(stub.get(), "gwen", made->text, &imported);
  EXPECT_EQ(refused_import.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(refused_import.error_message(),
              HasSubstr("actor 'gwen' is being recorded (take 'gwen-1'); stop the take before "
                        "changing its calibration"));
  const auto reset = [&] {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::ResetCalibrationRequest request;
    request.set_actor("gwen");
    v1::ResetCalibrationResponse response;
    return stub->ResetCalibration(&context, request, &response);
  };
  EXPECT_EQ(reset().error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  absl::StatusOr<double> femur =
      SynthesisedFemurLength(stub.get(), "gwen", made->stream.frames, 1, kFramePeriod);
  ASSERT_TRUE(femur.ok()) << femur.status();
  v1::TakeInfo stopped;
  {
    grpc::ClientContext context;
    Prepare(&context, "", std::chrono::seconds(10));
    v1::StopTakeRequest request;
    request.set_take("gwen-1");
    ASSERT_TRUE(stub->StopTake(&context, request, &stopped).ok());
  }
  EXPECT_GT(stopped.frames(), 0u);
  EXPECT_TRUE(stopped.calibrated());
  EXPECT_EQ(ReadFile(takes + "/gwen-1/calibration.json"), exported.calibration_json());
  absl::StatusOr<Motion> take = ReadBvh(takes + "/gwen-1/motion.bvh");
  ASSERT_TRUE(take.ok()) << take.status();
  const std::optional<int> tibia = take->skeleton.FindJoint("ltibia");
  ASSERT_TRUE(tibia.has_value());
  // The BVH's femur (the tibia's offset) is the calibrated one the synthesis used, not the
  // database's.
  EXPECT_NEAR(take->skeleton.joint(*tibia).offset_m.norm(), *femur, 1e-6);
  v1::SkeletonInfo reference;
  ASSERT_TRUE(GetSkeletonInfo(stub.get(), "", &reference).ok());
  EXPECT_GT(std::abs(*femur - JointLengths(reference).at("lfemur")), 1e-3);
  // The take has ended: the calibration may change again.
  EXPECT_TRUE(reset().ok());
}

TEST(CalibrationStateTest, RefusesAStateDirectoryItCannotCreate) {
  TempDir dir;
  WriteFile(dir.File("a-file"), "not a folder\n");
  std::string output;
  EXPECT_EQ(RunServerToExit({"--state-dir", dir.File("a-file")}, &output), 1);
  EXPECT_THAT(output, HasSubstr("state directory " + dir.File("a-file") + ": cannot create " +
                                dir.File("a-file") + "/calibrations"));
}

}  // namespace
}  // namespace posecast::testing
