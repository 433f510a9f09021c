#include "posecast/synth/window_database.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/alloc_counter.h"
#include "core/test_util.h"
#include "posecast/core/mirror.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

using ::posecast::testing::AllocationScope;
using ::posecast::testing::RandomSkeleton;
using ::testing::HasSubstr;

// Five short procedural sequences (one per behaviour) of 1.5 s at 40 fps.
const MotionDatabase& SmallDatabase() {
  static const MotionDatabase* db = [] {
    ProceduralOptions options;
    options.seconds_per_sequence = 1.5;
    options.variations_per_behaviour = 1;
    absl::StatusOr<MotionDatabase> built = BuildDefaultDatabase(options);
    EXPECT_TRUE(built.ok()) << built.status();
    return new MotionDatabase(*std::move(built));
  }();
  return *db;
}

const SensorLayout& Layout() {
  static const SensorLayout* layout = [] {
    absl::StatusOr<SensorLayout> created = SensorLayout::DefaultFor(SmallDatabase().skeleton());
    EXPECT_TRUE(created.ok()) << created.status();
    return new SensorLayout(*std::move(created));
  }();
  return *layout;
}

int64_t ExpectedWindows(const MotionDatabase& db, int m, std::span<const int> excluded = {}) {
  int64_t windows = 0;
  for (int s = 0; s < db.num_sequences(); ++s) {
    if (std::find(excluded.begin(), excluded.end(), s) != excluded.end()) continue;
    windows += std::max<int64_t>(0, db.sequence(s).num_frames - m);
  }
  return windows;
}

SensorFrame PredictedFrame(const WindowDatabase& windows, int64_t f) {
  const Skeleton& skeleton = windows.converter().canonical();
  SensorModelWorkspace workspace(skeleton);
  SensorFrame frame;
  EXPECT_TRUE(PredictSites(skeleton, Layout(), windows.canonical_frame(f), &workspace, &frame));
  return frame;
}

std::vector<double> Features(const SensorFrame& frame) {
  std::vector<double> out(kSensorFeatureDim);
  SensorFeatures(frame, out);
  return out;
}

// --- Invalid input -----------------------------------------------------------------------

TEST(WindowDatabaseTest, RefusesHistoryBelowOne) {
  WindowOptions options;
  options.history = 0;
  const auto built = WindowDatabase::Build(SmallDatabase(), Layout(), options);
  ASSERT_FALSE(built.ok());
  EXPECT_EQ(built.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(built.status().message(), HasSubstr("history must be at least 1 frame, got 0"));
}

TEST(WindowDatabaseTest, RefusesBadTranslationWeight) {
  for (const double weight : {-1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    WindowOptions options;
    options.translation_weight = weight;
    const auto built = WindowDatabase::Build(SmallDatabase(), Layout(), options);
    ASSERT_FALSE(built.ok()) << weight;
    EXPECT_THAT(built.status().message(),
                HasSubstr("translation_weight must be finite and non-negative"));
  }
}

TEST(WindowDatabaseTest, RefusesExcludedSequenceOutOfRange) {
  const MotionDatabase& db = SmallDatabase();
  for (const int bad : {-1, db.num_sequences()}) {
    const std::vector<int> excluded = {0, bad};
    const auto built = WindowDatabase::Build(db, Layout(), {}, excluded);
    ASSERT_FALSE(built.ok()) << bad;
    EXPECT_THAT(built.status().message(),
                HasSubstr(StrCat("excluded sequence index ", bad, " is out of range")));
  }
}

TEST(WindowDatabaseTest, RefusesLayoutOfAnotherSkeleton) {
  const Skeleton other = RandomSkeleton(3, 5);
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (SiteAttachment& site : sites) site.joint_name = other.joint_name(0);
  const absl::StatusOr<SensorLayout> layout = SensorLayout::Create(other, sites);
  ASSERT_TRUE(layout.ok()) << layout.status();
  const auto built = WindowDatabase::Build(SmallDatabase(), *layout, {});
  ASSERT_FALSE(built.ok());
  EXPECT_THAT(built.status().message(),
              HasSubstr("sensor layout was made for a skeleton with 5 joints"));
}

TEST(WindowDatabaseTest, FailsWhenNoWindowRemains) {
  const MotionDatabase& db = SmallDatabase();
  std::vector<int> all(db.num_sequences());
  for (int s = 0; s < db.num_sequences(); ++s) all[s] = s;
  auto built = WindowDatabase::Build(db, Layout(), {}, all);
  ASSERT_FALSE(built.ok());
  EXPECT_THAT(built.status().message(), HasSubstr("no window remains: none of the 0 kept"));

  WindowOptions long_history;
  long_history.history = 100000;
  built = WindowDatabase::Build(db, Layout(), long_history);
  ASSERT_FALSE(built.ok());
  EXPECT_THAT(built.status().message(), HasSubstr("has more than 100000 frames"));
}

// --- Valid input -------------------------------------------------------------------------

TEST(WindowDatabaseTest, CountsAndIndexing) {
  const MotionDatabase& db = SmallDatabase();
  for (const int m : {1, 3, 5}) {
    WindowOptions options;
    options.history = m;
    const auto windows = WindowDatabase::Build(db, Layout(), options);
    ASSERT_TRUE(windows.ok()) << windows.status();
    const int n = db.num_dofs();
    EXPECT_EQ(windows->num_windows(), ExpectedWindows(db, m));
    EXPECT_EQ(windows->num_frames(), db.num_frames());
    EXPECT_EQ(windows->history(), m);
    EXPECT_EQ(windows->num_dofs(), n);
    EXPECT_EQ(windows->input_dim(), m * n);
    EXPECT_EQ(windows->inputs().rows(), windows->num_windows());
    EXPECT_EQ(windows->inputs().cols(), m * n);
    EXPECT_EQ(windows->outputs().rows(), windows->num_windows());
    EXPECT_EQ(windows->outputs().cols(), n);
    EXPECT_EQ(windows->sensor_features().rows(), db.num_frames());
    EXPECT_EQ(windows->sensor_features().cols(), kSensorFeatureDim);
    int64_t f = 0;
    int w = 0;
    for (int s = 0; s < db.num_sequences(); ++s) {
      for (int64_t i = 0; i < db.sequence(s).num_frames; ++i, ++f) {
        EXPECT_EQ(windows->frame_sequence(f), s);
        if (i < m) {
          EXPECT_EQ(windows->window_ending_at(f), -1) << f;
        } else {
          ASSERT_EQ(windows->window_ending_at(f), w) << f;
          EXPECT_EQ(windows->window_end_frame(w), f);
          ++w;
        }
      }
    }
  }
}

TEST(WindowDatabaseTest, CanonicalFramesMatchTheConverterWithContinuousYaw) {
  const MotionDatabase& db = SmallDatabase();
  const auto windows = WindowDatabase::Build(db, Layout(), {});
  ASSERT_TRUE(windows.ok()) << windows.status();
  const int n = db.num_dofs();
  std::vector<double> expected(n);
  for (int64_t f = 0; f < windows->num_frames(); ++f) {
    const bool first = f == 0 || windows->frame_sequence(f - 1) != windows->frame_sequence(f);
    const double reference = first ? 0.0 : windows->canonical_frame(f - 1)[kRootYaw];
    windows->converter().ToCanonical(db.frame(f), expected, reference);
    const std::span<const double> got = windows->canonical_frame(f);
    ASSERT_EQ(got.size(), static_cast<size_t>(n));
    EXPECT_TRUE(std::equal(got.begin(), got.end(), expected.begin())) << f;
    if (!first) {
      EXPECT_LT(std::abs(got[kRootYaw] - reference), kPi);
    }
  }
}

TEST(WindowDatabaseTest, RowsEqualBuildInputOnTheSameFrames) {
  WindowOptions options;
  options.history = 3;
  options.translation_weight = 2.5;
  const auto windows = WindowDatabase::Build(SmallDatabase(), Layout(), options);
  ASSERT_TRUE(windows.ok()) << windows.status();
  const int m = options.history;
  const int n = windows->num_dofs();
  std::vector<double> row(windows->input_dim());
  std::vector<double> output(n);
  for (int w = 0; w < windows->num_windows(); w += 7) {
    const int64_t f = windows->window_end_frame(w);
    std::vector<std::span<const double>> history;
    for (int j = 1; j <= m; ++j) history.push_back(windows->canonical_frame(f - j));
    windows->BuildInput(history, row);
    for (int c = 0; c < windows->input_dim(); ++c) {
      ASSERT_EQ(windows->inputs()(w, c), static_cast<float>(row[c]))
          << "window " << w << " col " << c;
    }
    // Newest history frame is at its own heading: no floor offset, no yaw.
    EXPECT_NEAR(row[kRootTx], 0.0, 1e-12);
    EXPECT_NEAR(row[kRootTz], 0.0, 1e-12);
    EXPECT_NEAR(row[kRootYaw], 0.0, 1e-12);
    // Translation is weighted: the height shows it.
    EXPECT_NEAR(row[kRootTy], options.translation_weight * history[0][kRootTy], 1e-12);
    Normalize(windows->canonical_frame(f), HeadingOf(history[0]), output);
    for (int c = 0; c < n; ++c) {
      ASSERT_EQ(windows->outputs()(w, c), static_cast<float>(output[c])) << w << " " << c;
    }
  }
}

TEST(WindowDatabaseTest, TranslationWeightScalesOnlyInputTranslation) {
  WindowOptions one, two;
  two.translation_weight = 2.0;
  const auto a = WindowDatabase::Build(SmallDatabase(), Layout(), one);
  const auto b = WindowDatabase::Build(SmallDatabase(), Layout(), two);
  ASSERT_TRUE(a.ok() && b.ok());
  const int n = a->num_dofs();
  for (int c = 0; c < a->input_dim(); ++c) {
    const float scale = (c % n) < 3 ? 2.0f : 1.0f;
    // Doubling is exact in floating point, so the rows must match exactly.
    EXPECT_EQ(b->inputs().col(c), scale * a->inputs().col(c)) << c;
  }
  EXPECT_EQ(a->outputs(), b->outputs());
  EXPECT_EQ(a->sensor_features(), b->sensor_features());
}

TEST(WindowDatabaseTest, ExclusionRemovesExactlyThoseSequences) {
  const MotionDatabase& db = SmallDatabase();
  ASSERT_GE(db.num_sequences(), 4);
  const std::vector<int> excluded = {1, 3};
  const auto full = WindowDatabase::Build(db, Layout(), {});
  const auto part = WindowDatabase::Build(db, Layout(), {}, excluded);
  ASSERT_TRUE(full.ok() && part.ok());
  EXPECT_EQ(part->num_windows(), ExpectedWindows(db, 3, excluded));
  EXPECT_EQ(part->num_frames(),
            db.num_frames() - db.sequence(1).num_frames - db.sequence(3).num_frames);
  // Every kept frame and window is the full database's, in order.
  int64_t part_f = 0;
  for (int64_t f = 0; f < full->num_frames(); ++f) {
    const int s = full->frame_sequence(f);
    if (s == 1 || s == 3) continue;
    ASSERT_LT(part_f, part->num_frames());
    EXPECT_EQ(part->frame_sequence(part_f), s);
    const auto a = full->canonical_frame(f);
    const auto b = part->canonical_frame(part_f);
    EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin()));
    EXPECT_EQ(full->sensor_features().row(f), part->sensor_features().row(part_f));
    const int wa = full->window_ending_at(f);
    const int wb = part->window_ending_at(part_f);
    ASSERT_EQ(wa < 0, wb < 0);
    if (wa >= 0) {
      EXPECT_EQ(full->inputs().row(wa), part->inputs().row(wb));
      EXPECT_EQ(full->outputs().row(wa), part->outputs().row(wb));
    }
    ++part_f;
  }
  EXPECT_EQ(part_f, part->num_frames());
}

// --- Mirror images -------------------------------------------------------------------------

// With `mirror`, each kept sequence is followed by its mirror image: the same number of frames
// and windows again, canonical frames of the mirrored poses (their own yaw continuity), windows
// that never straddle the two copies.
TEST(WindowDatabaseTest, MirrorAddsEachSequencesMirrorImageAfterIt) {
  const MotionDatabase& db = SmallDatabase();
  WindowOptions options;
  options.mirror = true;
  const auto windows = WindowDatabase::Build(db, Layout(), options);
  ASSERT_TRUE(windows.ok()) << windows.status();
  EXPECT_EQ(windows->num_windows(), 2 * ExpectedWindows(db, 3));
  EXPECT_EQ(windows->num_frames(), 2 * db.num_frames());
  const PoseMirror mirror = *PoseMirror::Create(db.skeleton());
  const int n = db.num_dofs();
  std::vector<double> pose(n), mirrored(n), expected(n);
  int64_t f = 0;
  int mirrored_windows = 0;
  for (int s = 0; s < db.num_sequences(); ++s) {
    for (const bool is_mirror : {false, true}) {
      double reference = 0.0;
      for (int64_t i = 0; i < db.sequence(s).num_frames; ++i, ++f) {
        ASSERT_EQ(windows->frame_sequence(f), s) << f;
        ASSERT_EQ(windows->frame_mirrored(f), is_mirror) << f;
        const std::span<const float> source = db.frame(db.sequence(s).first_frame + i);
        std::copy(source.begin(), source.end(), pose.begin());
        if (is_mirror) {
          mirror.Apply(pose, mirrored);
          pose = mirrored;
        }
        windows->converter().ToCanonical(pose, expected, reference);
        const std::span<const double> got = windows->canonical_frame(f);
        for (int d = 0; d < n; ++d) EXPECT_NEAR(got[d], expected[d], 1e-6) << f << " dof " << d;
        reference = got[kRootYaw];
        EXPECT_EQ(windows->window_ending_at(f) < 0, i < 3) << f;
        if (is_mirror && i >= 3) ++mirrored_windows;
      }
    }
  }
  EXPECT_EQ(f, windows->num_frames());
  EXPECT_EQ(mirrored_windows, ExpectedWindows(db, 3));
  // The mirror image of a frame reads the sensors of the reflected body: the left hand's height
  // above the torso is the right hand's in the original, and so on for every site's height.
  const int64_t first = 0;
  const int64_t twin = db.sequence(0).num_frames;
  const std::vector<double> original = Features(PredictedFrame(*windows, first));
  const std::vector<double> reflected = Features(PredictedFrame(*windows, twin));
  const int lhand = static_cast<int>(SensorSite::kLeftHand);
  const int rhand = static_cast<int>(SensorSite::kRightHand);
  EXPECT_NEAR(reflected[3 * lhand + 1], original[3 * rhand + 1], 0.02);
  EXPECT_NEAR(reflected[3 * rhand + 1], original[3 * lhand + 1], 0.02);
}

TEST(WindowDatabaseTest, ExclusionRemovesASequenceWithItsMirrorImage) {
  const MotionDatabase& db = SmallDatabase();
  WindowOptions options;
  options.mirror = true;
  const std::vector<int> excluded = {2};
  const auto part = WindowDatabase::Build(db, Layout(), options, excluded);
  ASSERT_TRUE(part.ok()) << part.status();
  EXPECT_EQ(part->num_windows(), 2 * ExpectedWindows(db, 3, excluded));
  EXPECT_EQ(part->num_frames(), 2 * (db.num_frames() - db.sequence(2).num_frames));
  for (int64_t f = 0; f < part->num_frames(); ++f) ASSERT_NE(part->frame_sequence(f), 2);
}

TEST(WindowDatabaseTest, MirrorRefusesASkeletonThatDoesNotMirror) {
  RawSkeleton raw = SmallDatabase().skeleton().raw();
  for (RawJoint& joint : raw.joints) {
    if (joint.name == "rfoot") joint.rotation_order = EulerOrder::kXYZ;
  }
  absl::StatusOr<Skeleton> lopsided = BuildSkeleton(raw);
  ASSERT_TRUE(lopsided.ok()) << lopsided.status();
  Motion motion{"lopsided_walk", *lopsided, 40.0,
                std::vector<double>(static_cast<size_t>(10) * lopsided->num_dofs(), 0.0)};
  MotionDatabaseBuilder builder;
  ASSERT_TRUE(builder.Add(motion, "walk", "").ok());
  absl::StatusOr<MotionDatabase> db = MotionDatabase::FromBytes(*builder.Serialize());
  ASSERT_TRUE(db.ok()) << db.status();
  const SensorLayout layout = *SensorLayout::DefaultFor(db->skeleton());
  EXPECT_TRUE(WindowDatabase::Build(*db, layout, {}).ok());
  WindowOptions options;
  options.mirror = true;
  const auto windows = WindowDatabase::Build(*db, layout, options);
  ASSERT_FALSE(windows.ok());
  EXPECT_THAT(windows.status().message(),
              HasSubstr("sequence 'lopsided_walk': cannot learn from its mirror image: mirror: "
                        "joint 'lfoot' and its partner 'rfoot' rotate in different orders"));
}

TEST(WindowDatabaseTest, SensorFeaturesArePredictedFromEachFrame) {
  const auto windows = WindowDatabase::Build(SmallDatabase(), Layout(), {});
  ASSERT_TRUE(windows.ok()) << windows.status();
  const Skeleton& source = windows->converter().source();
  SensorModelWorkspace workspace(source);
  SensorFrame from_source;
  std::vector<double> source_pose(source.num_dofs());
  for (int64_t f = 0; f < windows->num_frames(); f += 11) {
    const std::vector<double> expected = Features(PredictedFrame(*windows, f));
    for (int c = 0; c < kSensorFeatureDim; ++c) {
      EXPECT_EQ(windows->sensor_features()(f, c), static_cast<float>(expected[c])) << f;
    }
    // The source skeleton and pose see the same sensors (FK agree).
    const std::span<const float> raw = SmallDatabase().frame(f);
    std::copy(raw.begin(), raw.end(), source_pose.begin());
    ASSERT_TRUE(PredictSites(source, Layout(), source_pose, &workspace, &from_source));
    const std::vector<double> via_source = Features(from_source);
    for (int c = 0; c < kSensorFeatureDim; ++c) EXPECT_NEAR(via_source[c], expected[c], 1e-6);
  }
}

TEST(SensorFeaturesTest, InvariantToTurningAndShiftingAllSensors) {
  const auto windows = WindowDatabase::Build(SmallDatabase(), Layout(), {});
  ASSERT_TRUE(windows.ok()) << windows.status();
  for (int64_t f = 0; f < windows->num_frames(); f += 17) {
    const SensorFrame frame = PredictedFrame(*windows, f);
    const std::vector<double> expected = Features(frame);
    for (const double angle : {-2.5, 0.4, 3.0, 9.0}) {
      const Eigen::Quaterniond turn(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()));
      const Eigen::Vector3d shift(3.0, 0.0, -1.5);
      SensorFrame moved = frame;
      for (SiteReading& site : moved.sites) {
        site.position_m = turn * site.position_m + shift;
        site.orientation = turn * site.orientation;
      }
      const std::vector<double> got = Features(moved);
      for (int c = 0; c < kSensorFeatureDim; ++c) EXPECT_NEAR(got[c], expected[c], 1e-9) << c;
    }
    // A tilt is not a change of heading: the features must notice it.
    SensorFrame tilted = frame;
    const Eigen::Quaterniond tilt(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()));
    for (SiteReading& site : tilted.sites) {
      site.position_m = tilt * site.position_m;
      site.orientation = tilt * site.orientation;
    }
    const std::vector<double> got = Features(tilted);
    double difference = 0.0;
    for (int c = 0; c < kSensorFeatureDim; ++c) difference += std::abs(got[c] - expected[c]);
    EXPECT_GT(difference, 0.1);
  }
}

TEST(SensorFeaturesTest, LayoutOfTheFeatureVector) {
  SensorFrame frame;
  const Eigen::Quaterniond torso_turn(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitY()));
  frame.sites[static_cast<int>(SensorSite::kTorso)].position_m = Eigen::Vector3d(2.0, 1.2, 3.0);
  frame.sites[static_cast<int>(SensorSite::kTorso)].orientation = torso_turn;
  // Head 0.5 m straight ahead of the torso (its +z), upright.
  frame.sites[static_cast<int>(SensorSite::kHead)].position_m =
      Eigen::Vector3d(2.0, 1.2, 3.0) + torso_turn * Eigen::Vector3d(0.0, 0.3, 0.5);
  frame.sites[static_cast<int>(SensorSite::kHead)].orientation = torso_turn;
  const std::vector<double> features = Features(frame);
  const int head = static_cast<int>(SensorSite::kHead) * 3;
  EXPECT_NEAR(features[head + 0], 0.0, 1e-12);
  EXPECT_NEAR(features[head + 1], 0.3, 1e-12);
  EXPECT_NEAR(features[head + 2], 0.5, 1e-12);
  const int head_ori = 18 + static_cast<int>(SensorSite::kHead) * 6;
  const std::vector<double> identity_columns = {1, 0, 0, 0, 1, 0};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(features[head_ori + i], identity_columns[i], 1e-12);
  EXPECT_NEAR(features[kSensorFeatureDim - 1], 1.2, 1e-12);
}

TEST(SensorFeaturesTest, InvalidSitesGiveZeros) {
  const auto windows = WindowDatabase::Build(SmallDatabase(), Layout(), {});
  ASSERT_TRUE(windows.ok()) << windows.status();
  const SensorFrame frame = PredictedFrame(*windows, 5);
  const std::vector<double> all = Features(frame);
  std::vector<double> mask(kSensorFeatureDim);
  SensorFeatureMask(frame, mask);
  EXPECT_TRUE(std::all_of(mask.begin(), mask.end(), [](double v) { return v == 1.0; }));

  const int hand = static_cast<int>(SensorSite::kLeftHand);
  SensorFrame no_hand_position = frame;
  no_hand_position.sites[hand].position_valid = false;
  std::vector<double> got = Features(no_hand_position);
  SensorFeatureMask(no_hand_position, mask);
  for (int c = 0; c < kSensorFeatureDim; ++c) {
    const bool dropped = c >= 3 * hand && c < 3 * hand + 3;
    EXPECT_EQ(got[c], dropped ? 0.0 : all[c]) << c;
    EXPECT_EQ(mask[c], dropped ? 0.0 : 1.0) << c;
  }

  SensorFrame no_hand_orientation = frame;
  no_hand_orientation.sites[hand].orientation_valid = false;
  got = Features(no_hand_orientation);
  SensorFeatureMask(no_hand_orientation, mask);
  for (int c = 0; c < kSensorFeatureDim; ++c) {
    const bool dropped = c >= 18 + 6 * hand && c < 18 + 6 * hand + 6;
    EXPECT_EQ(got[c], dropped ? 0.0 : all[c]) << c;
    EXPECT_EQ(mask[c], dropped ? 0.0 : 1.0) << c;
  }

  // Without the torso orientation there is no heading: only the height is left.
  SensorFrame no_torso_orientation = frame;
  no_torso_orientation.sites[static_cast<int>(SensorSite::kTorso)].orientation_valid = false;
  got = Features(no_torso_orientation);
  SensorFeatureMask(no_torso_orientation, mask);
  for (int c = 0; c < kSensorFeatureDim - 1; ++c) {
    EXPECT_EQ(got[c], 0.0) << c;
    EXPECT_EQ(mask[c], 0.0) << c;
  }
  EXPECT_EQ(got.back(), all.back());

  // Without the torso position no relative position or height is defined.
  SensorFrame no_torso_position = frame;
  no_torso_position.sites[static_cast<int>(SensorSite::kTorso)].position_valid = false;
  got = Features(no_torso_position);
  SensorFeatureMask(no_torso_position, mask);
  for (int c = 0; c < kSensorFeatureDim; ++c) {
    const bool dropped = c < 18 || c == kSensorFeatureDim - 1;
    EXPECT_EQ(got[c], dropped ? 0.0 : all[c]) << c;
    EXPECT_EQ(mask[c], dropped ? 0.0 : 1.0) << c;
  }
}

// At the torso's own heading, SensorFeaturesAtHeading reproduces SensorFeatures; without the
// torso orientation it still gives the positions, the height and the other sites' orientations
// (turned by the given heading), and without the torso position the orientations alone.
TEST(SensorFeaturesTest, FeaturesAtHeadingKeepWhatIsMeasured) {
  const auto windows = WindowDatabase::Build(SmallDatabase(), Layout(), {});
  ASSERT_TRUE(windows.ok()) << windows.status();
  const SensorFrame frame = PredictedFrame(*windows, 7);
  const std::vector<double> all = Features(frame);
  const int torso = static_cast<int>(SensorSite::kTorso);
  const Eigen::Matrix3d r = frame.sites[torso].orientation.toRotationMatrix();
  const double torso_yaw = std::atan2(r(0, 2), r(2, 2));
  std::vector<double> got(kSensorFeatureDim), mask(kSensorFeatureDim);
  SensorFeaturesAtHeading(frame, torso_yaw, got, mask);
  for (int c = 0; c < kSensorFeatureDim; ++c) {
    EXPECT_NEAR(got[c], all[c], 1e-12) << c;
    EXPECT_EQ(mask[c], 1.0) << c;
  }

  SensorFrame no_torso_orientation = frame;
  no_torso_orientation.sites[torso].orientation_valid = false;
  SensorFeaturesAtHeading(no_torso_orientation, torso_yaw, got, mask);
  for (int c = 0; c < kSensorFeatureDim; ++c) {
    const bool dropped = c >= 18 + 6 * torso && c < 18 + 6 * torso + 6;
    EXPECT_NEAR(got[c], dropped ? 0.0 : all[c], 1e-12) << c;
    EXPECT_EQ(mask[c], dropped ? 0.0 : 1.0) << c;
  }

  SensorFrame no_torso = no_torso_orientation;
  no_torso.sites[torso].position_valid = false;
  SensorFeaturesAtHeading(no_torso, torso_yaw, got, mask);
  for (int c = 0; c < kSensorFeatureDim; ++c) {
    const bool orientation = c >= 18 && c < kSensorFeatureDim - 1;
    const bool dropped = !orientation || (c >= 18 + 6 * torso && c < 18 + 6 * torso + 6);
    EXPECT_NEAR(got[c], dropped ? 0.0 : all[c], 1e-12) << c;
    EXPECT_EQ(mask[c], dropped ? 0.0 : 1.0) << c;
  }
}

TEST(WindowDatabaseTest, BuildInputAndFeaturesDoNotAllocate) {
  const auto windows = WindowDatabase::Build(SmallDatabase(), Layout(), {});
  ASSERT_TRUE(windows.ok()) << windows.status();
  const std::array<std::span<const double>, 3> history = {
      windows->canonical_frame(10), windows->canonical_frame(9), windows->canonical_frame(8)};
  std::vector<double> row(windows->input_dim());
  const SensorFrame frame = PredictedFrame(*windows, 10);
  std::vector<double> features(kSensorFeatureDim), mask(kSensorFeatureDim);
  const AllocationScope scope;
  windows->BuildInput(history, row);
  SensorFeatures(frame, features);
  SensorFeatureMask(frame, mask);
  EXPECT_EQ(scope.allocations(), 0u);
}

}  // namespace
}  // namespace posecast::synth
