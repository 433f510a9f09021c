#include "posecast/synth/calibration_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "posecast/core/asf.h"
#include "posecast/core/procedural.h"
#include "posecast/synth/calibration_file_json.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::synth {
namespace {

using ::testing::HasSubstr;

// A minimal calibration file: the default skeleton and its default layout.
nlohmann::json MinimalFile() {
  const Skeleton skeleton = MakeDefaultSkeleton();
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton);
  nlohmann::json j;
  j["format"] = "posecast-calibration";
  j["version"] = 1;
  j["actor"] = "bob";
  j["calibrated_unix_ns"] = int64_t{1765670400000000000};
  j["rms_position_mm"] = 2.5;
  j["rms_orientation_deg"] = 0.4;
  j["skeleton_asf"] = *WriteAsf(skeleton);
  for (SensorSite site : kAllSensorSites) {
    const SiteAttachment& a = layout.site(site);
    j["sensors"][std::string(SensorSiteName(site))] =
        nlohmann::json(SensorOffsetJson(a.joint_name, a.offset));
  }
  return j;
}

TEST(CalibrationFileTest, ParsesTheBodyAndTheServerFields) {
  absl::StatusOr<CalibratedBody> body = ParseCalibrationFile(MinimalFile().dump(), "bob.json");
  ASSERT_TRUE(body.ok()) << body.status();
  const Skeleton expected = MakeDefaultSkeleton();
  EXPECT_TRUE(body->skeleton.SameTopology(expected));
  EXPECT_EQ(*BoneLengths(body->skeleton), *BoneLengths(expected));
  const SensorLayout layout = *SensorLayout::DefaultFor(expected);
  for (SensorSite site : kAllSensorSites) {
    EXPECT_EQ(body->layout.site(site).joint_name, layout.site(site).joint_name);
    EXPECT_EQ(body->layout.joint(site), layout.joint(site));
    EXPECT_TRUE(body->layout.site(site).offset.translation_m.isApprox(
        layout.site(site).offset.translation_m, 1e-15));
  }
  EXPECT_EQ(body->info.actor, "bob");
  EXPECT_EQ(body->info.calibrated_unix_ns, 1765670400000000000);
  EXPECT_DOUBLE_EQ(body->rms_position_mm, 2.5);
  EXPECT_DOUBLE_EQ(body->rms_orientation_deg, 0.4);
}

TEST(CalibrationFileTest, ATruthFileWithoutFormatOrServerFieldsIsABodyToo) {
  nlohmann::json j = MinimalFile();
  for (const char* key : {"format", "version", "actor", "calibrated_unix_ns", "rms_position_mm",
                          "rms_orientation_deg"}) {
    j.erase(key);
  }
  absl::StatusOr<CalibratedBody> body = ParseCalibrationFile(j.dump(), "truth.json");
  ASSERT_TRUE(body.ok()) << body.status();
  EXPECT_EQ(body->info.actor, "");
  EXPECT_EQ(body->info.calibrated_unix_ns, 0);
  EXPECT_EQ(body->rms_position_mm, 0.0);
}

TEST(CalibrationFileTest, RejectsBadFilesNamingTheField) {
  struct Case {
    std::string what;
    std::function<void(nlohmann::json&)> edit;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"format", [](nlohmann::json& j) { j["format"] = "posecast-skeleton-model"; },
       "f.json: \"format\" is \"posecast-skeleton-model\", expected \"posecast-calibration\""},
      {"version", [](nlohmann::json& j) { j["version"] = 2; },
       "f.json: expected \"version\" 1 (this build reads calibration files of version 1)"},
      {"no skeleton", [](nlohmann::json& j) { j.erase("skeleton_asf"); },
       "f.json: expected a string \"skeleton_asf\""},
      {"bad skeleton", [](nlohmann::json& j) { j["skeleton_asf"] = ":version 1.10\n:root\n"; },
       "f.json: skeleton_asf"},
      {"no sensors", [](nlohmann::json& j) { j.erase("sensors"); },
       "f.json: expected an object \"sensors\""},
      {"missing site", [](nlohmann::json& j) { j["sensors"].erase("left_ankle"); },
       "f.json: sensors.left_ankle: missing"},
      {"site fields", [](nlohmann::json& j) { j["sensors"]["head"].erase("joint"); },
       "f.json: sensors.head: expected \"joint\", \"translation_m\" and \"rotation_wxyz\""},
      {"translation",
       [](nlohmann::json& j) {
         j["sensors"]["torso"]["translation_m"] = {1, 2};
       },
       "f.json: sensors.torso.translation_m: expected 3 numbers"},
      {"rotation size",
       [](nlohmann::json& j) {
         j["sensors"]["left_hand"]["rotation_wxyz"] = {1, 0, 0};
       },
       "f.json: sensors.left_hand.rotation_wxyz: expected 4 numbers"},
      {"rotation norm",
       [](nlohmann::json& j) {
         j["sensors"]["left_hand"]["rotation_wxyz"] = {1, 1, 0, 0};
       },
       "f.json: sensors.left_hand.rotation_wxyz: not a unit quaternion"},
      {"joint", [](nlohmann::json& j) { j["sensors"]["right_hand"]["joint"] = "tail"; },
       "f.json: "},
      {"rms", [](nlohmann::json& j) { j["rms_position_mm"] = -1; },
       "f.json: \"rms_position_mm\": expected a number ≥ 0"},
      {"actor", [](nlohmann::json& j) { j["actor"] = 7; }, "f.json: \"actor\": expected a string"},
      {"time", [](nlohmann::json& j) { j["calibrated_unix_ns"] = "yesterday"; },
       "f.json: \"calibrated_unix_ns\": expected an integer ≥ 0"},
  };
  for (const Case& c : cases) {
    nlohmann::json j = MinimalFile();
    c.edit(j);
    absl::StatusOr<CalibratedBody> body = ParseCalibrationFile(j.dump(), "f.json");
    ASSERT_FALSE(body.ok()) << c.what;
    EXPECT_EQ(body.status().code(), absl::StatusCode::kInvalidArgument) << c.what;
    EXPECT_THAT(std::string(body.status().message()), HasSubstr(c.message)) << c.what;
  }
  EXPECT_EQ(ParseCalibrationFile("[1, 2]", "f.json").status().message(),
            "f.json: not a JSON object");
  EXPECT_EQ(ParseCalibrationFile("{\"format\": ", "f.json").status().message(),
            "f.json: not a JSON object");
  // A site on a joint the skeleton lacks names the site.
  nlohmann::json j = MinimalFile();
  j["sensors"]["right_hand"]["joint"] = "tail";
  EXPECT_THAT(std::string(ParseCalibrationFile(j.dump(), "f.json").status().message()),
              HasSubstr("tail"));
}

TEST(CalibrationFileTest, StampingSetsWhoAndWhenAndKeepsEverythingElse) {
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(MinimalFile().dump());
  j["poses"] = {{"t_pose", 1.5}};  // a field the reader does not know is kept
  absl::StatusOr<std::string> stamped = StampCalibrationFile(
      j.dump(), "in.json", {.actor = "carol", .calibrated_unix_ns = 1800000000000000000});
  ASSERT_TRUE(stamped.ok()) << stamped.status();
  absl::StatusOr<CalibratedBody> body = ParseCalibrationFile(*stamped, "out.json");
  ASSERT_TRUE(body.ok()) << body.status();
  EXPECT_EQ(body->info.actor, "carol");
  EXPECT_EQ(body->info.calibrated_unix_ns, 1800000000000000000);
  EXPECT_EQ(*BoneLengths(body->skeleton), *BoneLengths(MakeDefaultSkeleton()));
  EXPECT_DOUBLE_EQ(body->rms_position_mm, 2.5);
  nlohmann::ordered_json out = nlohmann::ordered_json::parse(*stamped);
  std::vector<std::string> keys;
  for (const auto& [key, value] : out.items()) keys.push_back(key);
  // The input's order (MinimalFile's keys are sorted, "poses" appended) after the four stamped.
  EXPECT_THAT(keys, ::testing::ElementsAre("format", "version", "actor", "calibrated_unix_ns",
                                           "rms_orientation_deg", "rms_position_mm", "sensors",
                                           "skeleton_asf", "poses"));
  EXPECT_EQ(out["poses"]["t_pose"], 1.5);
  EXPECT_EQ(out["skeleton_asf"], j["skeleton_asf"]);

  // A truth file (no format, no server fields) becomes a calibration file; empty info removes
  // the fields.
  for (const char* key : {"format", "version", "actor", "calibrated_unix_ns"}) j.erase(key);
  stamped = StampCalibrationFile(j.dump(), "truth.json", {});
  ASSERT_TRUE(stamped.ok()) << stamped.status();
  out = nlohmann::ordered_json::parse(*stamped);
  EXPECT_EQ(out["format"], "posecast-calibration");
  EXPECT_EQ(out["version"], 1);
  EXPECT_FALSE(out.contains("actor"));
  EXPECT_FALSE(out.contains("calibrated_unix_ns"));

  // What the reader refuses, stamping refuses with the same message.
  j["sensors"].erase("head");
  EXPECT_EQ(StampCalibrationFile(j.dump(), "in.json", {.actor = "carol"}).status(),
            ParseCalibrationFile(j.dump(), "in.json").status());
}

TEST(CalibrationFileTest, SensorPlacementNeedsNoSkeleton) {
  nlohmann::json j = MinimalFile();
  j.erase("skeleton_asf");
  j["bone_lengths_m"] = {{"lfemur", 0.45}};
  absl::StatusOr<SensorPlacement> placement = ParseSensorPlacement(j.dump(), "truth.json");
  ASSERT_TRUE(placement.ok()) << placement.status();
  EXPECT_EQ(placement->sites[static_cast<int>(SensorSite::kHead)].joint_name, "head");
  EXPECT_EQ(placement->bone_lengths_m.at("lfemur"), 0.45);
  j["bone_lengths_m"]["lfemur"] = "long";
  EXPECT_EQ(ParseSensorPlacement(j.dump(), "truth.json").status().message(),
            "truth.json: bone_lengths_m.lfemur: expected a number");
}

}  // namespace
}  // namespace posecast::synth
