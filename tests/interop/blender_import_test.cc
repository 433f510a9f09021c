// posecast's BVH in Debian's Blender (blender -b, its own io_anim_bvh importer): a CMU sequence
// exported from a database by `posecast-db export-bvh`, and a take's motion.bvh recorded by the
// real posecast-server. Blender evaluates the imported armature at several frames; every joint's
// world position (its pose bone's head) must equal posecast's forward kinematics of the same pose
// within 0.1 mm, after undoing Blender's Z-up axis conversion.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "posecast/client/client.h"
#include "posecast/core/bvh.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/motion_database.h"
#include "tests/client/client_test_util.h"

namespace posecast {
namespace {

namespace fs = std::filesystem;
using client::testing::ReadFile;
using client::testing::RunProcess;
using client::testing::TempDir;
using client::testing::WaitFor;
using std::chrono::milliseconds;
using std::chrono::seconds;

// The interop target of DESIGN.md §5.
constexpr double kJointToleranceM = 1e-4;

// Blender's importer maps BVH (x, y, z) to its Z-up world as (x, −z, y); this undoes it.
Eigen::Vector3d FromBlender(const nlohmann::json& p) {
  return Eigen::Vector3d(p[0].get<double>(), p[2].get<double>(), -p[1].get<double>());
}

// Runs tests/interop/blender_joints.py on `bvh`: joint name → world position (posecast axes)
// per requested frame.
std::map<int, std::map<std::string, Eigen::Vector3d>> BlenderJoints(const std::string& bvh,
                                                                    const std::vector<int>& frames,
                                                                    const TempDir& dir) {
  const std::string out = dir.File("blender.json");
  std::vector<std::string> frame_names;
  for (int f : frames) frame_names.push_back(std::to_string(f));
  std::string log;
  const int code = RunProcess(
      {POSECAST_BLENDER, "-b", "--factory-startup", "--python-exit-code", "3", "--python",
       POSECAST_BLENDER_SCRIPT, "--", bvh, out, absl::StrJoin(frame_names, ",")},
      &log, seconds(300));
  EXPECT_EQ(code, 0) << POSECAST_BLENDER << " (Debian's blender; scripts/setup.sh installs it):\n"
                     << log;
  std::map<int, std::map<std::string, Eigen::Vector3d>> joints;
  if (code != 0) return joints;
  const nlohmann::json j = nlohmann::json::parse(ReadFile(out));
  for (int f : frames) {
    for (const auto& [name, p] : j.at("frames").at(std::to_string(f)).items()) {
      joints[f][name] = FromBlender(p);
    }
  }
  return joints;
}

// Compares Blender's joints with posecast's FK of `poses[f]` for each frame; returns the largest
// error (m).
double ExpectJointsMatch(const Skeleton& skeleton, const std::map<int, std::vector<double>>& poses,
                         const std::map<int, std::map<std::string, Eigen::Vector3d>>& blender) {
  double max_error_m = 0.0;
  GlobalPose global(skeleton);
  for (const auto& [f, pose] : poses) {
    EXPECT_TRUE(ForwardKinematics(skeleton, pose, &global));
    auto it = blender.find(f);
    if (it == blender.end()) {
      ADD_FAILURE() << "Blender gave no joints for frame " << f;
      continue;
    }
    EXPECT_EQ(it->second.size(), static_cast<size_t>(skeleton.num_joints())) << "frame " << f;
    for (int j = 0; j < skeleton.num_joints(); ++j) {
      const auto joint = it->second.find(skeleton.joint_name(j));
      if (joint == it->second.end()) {
        ADD_FAILURE() << "Blender has no bone " << skeleton.joint_name(j);
        continue;
      }
      const double error = (joint->second - global.joints[j].translation_m).norm();
      max_error_m = std::max(max_error_m, error);
      EXPECT_LE(error, kJointToleranceM)
          << "frame " << f << " joint " << skeleton.joint_name(j) << ": Blender "
          << joint->second.transpose() << ", posecast "
          << global.joints[j].translation_m.transpose();
    }
  }
  return max_error_m;
}

// Every joint of a BVH posecast wrote has 0 or 3 rotation channels (what importers accept).
void ExpectZeroOrThreeRotationChannels(const std::string& bvh) {
  int joints = 0;
  for (absl::string_view line : absl::StrSplit(bvh.substr(0, bvh.find("MOTION")), '\n')) {
    const size_t at = line.find("CHANNELS ");
    if (at == absl::string_view::npos) continue;
    ++joints;
    int rotations = 0;
    for (absl::string_view word : absl::StrSplit(line.substr(at), ' ')) {
      rotations += absl::EndsWith(word, "rotation") ? 1 : 0;
    }
    EXPECT_TRUE(rotations == 0 || rotations == 3) << line;
  }
  EXPECT_GT(joints, 20);
}

TEST(BlenderImport, ACmuSequenceExportedFromTheDatabaseHasPosecastsJointPositions) {
  const fs::path amc = fs::path(POSECAST_SHARED_DATA) / "cmu/subjects/02/02_01.amc.gz";
  if (!fs::exists(amc)) {
    GTEST_SKIP() << "real mocap corpus not found at " POSECAST_SHARED_DATA << "; skipping";
  }
  TempDir dir;
  std::string log;
  ASSERT_EQ(RunProcess({POSECAST_DB_BIN, "import", "--out", dir.File("cmu.pcdb"), "--fps", "40",
                        "--label", "walk", amc.string()},
                       &log, seconds(120)),
            0)
      << log;
  ASSERT_EQ(RunProcess({POSECAST_DB_BIN, "export-bvh", dir.File("cmu.pcdb"), "--sequence", "02_01",
                        "--out", dir.File("02_01.bvh")},
                       &log, seconds(120)),
            0)
      << log;
  ExpectZeroOrThreeRotationChannels(ReadFile(dir.File("02_01.bvh")));
  absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(dir.File("cmu.pcdb"));
  ASSERT_TRUE(db.ok()) << db.status();
  const std::optional<int> s = db->FindSequence("02_01");
  ASSERT_TRUE(s.has_value());
  const Motion motion = db->ExtractMotion(*s);
  const int n = motion.num_frames();
  ASSERT_GT(n, 20);
  const std::vector<int> frames = {0, n / 4, n / 2, 3 * n / 4, n - 1};
  std::map<int, std::vector<double>> poses;
  for (int f : frames) poses[f].assign(motion.frame(f).begin(), motion.frame(f).end());
  const auto blender = BlenderJoints(dir.File("02_01.bvh"), frames, dir);
  ASSERT_FALSE(blender.empty());
  const double max_error_m = ExpectJointsMatch(motion.skeleton, poses, blender);
  std::cout << "[blender] CMU 02_01: " << motion.skeleton.num_joints() << " joints x "
            << frames.size() << " frames, max joint error " << max_error_m * 1e3 << " mm\n";
  ::testing::Test::RecordProperty("max_joint_error_mm", std::to_string(max_error_m * 1e3));
}

TEST(BlenderImport, ATakesMotionBvhHasTheJointPositionsOfThePosesSubscribersSaw) {
  TempDir dir;
  client::testing::ServerProcess server({"--takes-dir", dir.File("takes")});
  std::string error;
  ASSERT_TRUE(server.Start(&error)) << error;
  client::ClientOptions options;
  options.server = server.address();
  options.connect_timeout = seconds(10);
  absl::StatusOr<std::unique_ptr<client::Client>> connected = client::Client::Connect(options);
  ASSERT_TRUE(connected.ok()) << connected.status();
  client::Client& c = **connected;
  ASSERT_TRUE(c.CreateActor("ann").ok());

  std::mutex mu;
  std::map<uint64_t, std::vector<double>> seen;  // sequence → pose
  client::SubscribeOptions sub_options;
  sub_options.actor = "ann";
  sub_options.server_queue_size = 1024;
  auto sub = c.Subscribe(sub_options, [&](const client::Pose& pose) {
    std::lock_guard lock(mu);
    seen[pose.sequence] = pose.dof_values;
  });
  ASSERT_TRUE(sub.ok()) << sub.status();
  ASSERT_TRUE(WaitFor([&] { return c.GetActor("ann")->subscribers == 1; }, seconds(10)));
  ASSERT_TRUE(c.StartTake("ann", "walk-1").ok());
  {
    auto publisher = c.Publish("ann");
    ASSERT_TRUE(publisher.ok()) << publisher.status();
    const auto& walk = client::testing::SimulatedWalk();
    const int64_t t0 = client::NowUnixNs();
    auto next = std::chrono::steady_clock::now();
    constexpr uint64_t kFrames = 80;
    for (uint64_t i = 0; i < kFrames; ++i) {
      ASSERT_TRUE((*publisher)
                      ->Send(walk[(i * 5) % walk.size()], i + 1, t0 + int64_t(i) * 25'000'000)
                      .ok());
      next += milliseconds(25);
      std::this_thread::sleep_until(next);
    }
    ASSERT_TRUE((*publisher)->WaitForAcks(kFrames, seconds(20)));
    ASSERT_TRUE((*publisher)->Finish().ok());
  }
  uint64_t synthesised = 0;
  ASSERT_TRUE(WaitFor(
      [&] {
        absl::StatusOr<client::ActorInfo> info = c.GetActor("ann");
        synthesised = info.ok() ? info->frames_synthesized : 0;
        return info.ok() && info->frames_synthesized + info->frames_dropped >= 80;
      },
      seconds(60)));
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard lock(mu);
        return seen.size() >= synthesised;
      },
      seconds(30)));
  absl::StatusOr<client::TakeInfo> stopped = c.StopTake("walk-1");
  ASSERT_TRUE(stopped.ok()) << stopped.status();
  ASSERT_TRUE(c.DownloadTake("walk-1", "motion.bvh", dir.File("motion.bvh")).ok());
  ASSERT_TRUE(c.DownloadTake("walk-1", "frames.csv", dir.File("frames.csv")).ok());
  ExpectZeroOrThreeRotationChannels(ReadFile(dir.File("motion.bvh")));
  absl::StatusOr<client::ActorSkeleton> skeleton = c.GetSkeleton("ann");
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();

  // frames.csv: sequence,capture_unix_ns,solved_unix_ns,sites_missing,prior_only,bvh_frame.
  const std::vector<std::string> rows =
      absl::StrSplit(ReadFile(dir.File("frames.csv")), '\n', absl::SkipEmpty());
  ASSERT_GT(rows.size(), 20u);
  std::map<int, std::vector<double>> poses;  // BVH frame → pose
  {
    std::lock_guard lock(mu);
    for (size_t i : {size_t{1}, rows.size() / 3, rows.size() / 2, rows.size() - 1}) {
      const std::vector<std::string> fields = absl::StrSplit(rows[i], ',');
      ASSERT_EQ(fields.size(), 6u) << rows[i];
      const auto pose = seen.find(std::stoull(fields[0]));
      ASSERT_NE(pose, seen.end()) << "sequence " << fields[0] << " was not received";
      poses[std::stoi(fields[5])] = pose->second;
    }
  }
  std::vector<int> frames;
  for (const auto& [f, pose] : poses) frames.push_back(f);
  const auto blender = BlenderJoints(dir.File("motion.bvh"), frames, dir);
  ASSERT_FALSE(blender.empty());
  const double max_error_m = ExpectJointsMatch(skeleton->skeleton, poses, blender);
  std::cout << "[blender] take: " << skeleton->skeleton.num_joints() << " joints x "
            << frames.size() << " frames, max joint error " << max_error_m * 1e3 << " mm\n";
  ::testing::Test::RecordProperty("max_joint_error_mm", std::to_string(max_error_m * 1e3));
}

}  // namespace
}  // namespace posecast
