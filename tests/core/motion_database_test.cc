#include "posecast/core/motion_database.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>

#include "core/test_util.h"
#include "posecast/core/database_format.h"
#include "posecast/core/file_io.h"

namespace posecast {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Status messages are absl::string_view (not std::string_view with Debian's abseil); the
// matchers below accept both.
auto AsString() {
  return [](absl::string_view v) { return std::string(v); };
}
auto HasSubstr(const std::string& s) {
  return ::testing::ResultOf(AsString(), ::testing::HasSubstr(s));
}
auto StartsWith(const std::string& s) {
  return ::testing::ResultOf(AsString(), ::testing::StartsWith(s));
}

// ---------------------------------------------------------------------------------------------
// The golden construction. Hand-built rather than random so that the golden file does not depend
// on the standard library's distributions; it exercises every stored field: units, limits, ASF
// bones, pre-rotations, all DOF counts (0-3 rotations), end sites, two skeletons, empty strings.

RawSkeleton GoldenRawSkeleton(const std::string& name, double scale) {
  RawSkeleton raw;
  raw.name = name;
  raw.units = {0.0254, true};
  RawJoint root;
  root.name = "root";
  root.offset_m = Eigen::Vector3d(0.1, 0.9, -0.2) * scale;
  root.rotation_order = EulerOrder::kZYX;
  root.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz},
               {DofType::kRz}, {DofType::kRy}, {DofType::kRx}};
  RawJoint lhip;
  lhip.name = "lhip";
  lhip.parent = 0;
  lhip.offset_m = Eigen::Vector3d(0.1, -0.05, 0.0) * scale;
  lhip.pre_rotation = Eigen::Quaterniond(0.9, 0.1, -0.2, 0.3).normalized();
  lhip.rotation_order = EulerOrder::kXYZ;
  lhip.dofs = {{DofType::kRx, -1.0, 2.0}, {DofType::kRy, -0.5, 0.5}, {DofType::kRz, -kInf, 1.0}};
  lhip.asf = AsfBone{1, Eigen::Vector3d(0, -1, 0), 0.45 * scale, Eigen::Vector3d(0.1, 0.2, 0.3),
                     EulerOrder::kZYX};
  RawJoint lknee;
  lknee.name = "lknee";
  lknee.parent = 1;
  lknee.offset_m = Eigen::Vector3d(0.0, -0.45, 0.0) * scale;
  lknee.rotation_order = EulerOrder::kYXZ;
  lknee.dofs = {{DofType::kRx, 0.0, 2.5}};
  lknee.asf = AsfBone{2, Eigen::Vector3d(0, -0.8, 0.6), 0.4 * scale, Eigen::Vector3d(-0.5, 0, 1),
                      EulerOrder::kXZY};
  RawJoint rhip;
  rhip.name = "rhip";
  rhip.parent = 0;
  rhip.offset_m = Eigen::Vector3d(-0.1, -0.05, 0.0) * scale;
  rhip.rotation_order = EulerOrder::kZXY;
  rhip.dofs = {{DofType::kRy}, {DofType::kRz, -3.0, kInf}};
  RawJoint spine;
  spine.name = "spine";
  spine.parent = 0;
  spine.offset_m = Eigen::Vector3d(0.0, 0.1, 0.0) * scale;
  spine.pre_rotation = Eigen::Quaterniond(0.5, 0.5, 0.5, 0.5);
  spine.rotation_order = EulerOrder::kYZX;
  raw.joints = {root, lhip, lknee, rhip, spine};
  raw.end_sites = {{"ltoe", 2, Eigen::Vector3d(0, -0.4, 0.1) * scale},
                   {"head_end", 4, Eigen::Vector3d(0, 0.3, 0) * scale}};
  return raw;
}

Skeleton GoldenSkeleton(const std::string& name, double scale) {
  absl::StatusOr<Skeleton> s = BuildSkeleton(GoldenRawSkeleton(name, scale));
  EXPECT_TRUE(s.ok()) << s.status();
  return *std::move(s);
}

struct GoldenSequence {
  const char* name;
  const char* label;
  const char* subject;
  const char* source;
  int skeleton;
  double fps;
  int frames;
};
constexpr GoldenSequence kGoldenSequences[] = {
    {"walk_01", "walk", "S01", "cmu/walk_01.amc", 0, 120.0, 5},
    {"run_02", "run", "S02", "", 1, 40.0, 3},
    {"idle", "", "S01", "bvh/idle.bvh", 0, 30.0, 2},
};
constexpr int kGoldenDofs = 12;
constexpr int kGoldenFrames = 10;

// Exactly representable in float32, distinct everywhere.
double GoldenValue(int sequence, int frame, int dof) {
  return sequence * 100.0 + frame - 2.0 + dof * 0.125;
}

std::vector<Motion> GoldenMotions() {
  const Skeleton skeletons[] = {GoldenSkeleton("golden_a", 1.0), GoldenSkeleton("golden_b", 1.1)};
  std::vector<Motion> motions;
  for (int s = 0; s < 3; ++s) {
    const GoldenSequence& g = kGoldenSequences[s];
    Motion m;
    m.name = g.name;
    m.skeleton = skeletons[g.skeleton];
    m.fps = g.fps;
    for (int f = 0; f < g.frames; ++f) {
      for (int d = 0; d < kGoldenDofs; ++d) m.poses.push_back(GoldenValue(s, f, d));
    }
    motions.push_back(std::move(m));
  }
  return motions;
}

MotionDatabaseBuilder GoldenBuilder() {
  MotionDatabaseBuilder builder;
  const std::vector<Motion> motions = GoldenMotions();
  for (int s = 0; s < 3; ++s) {
    const GoldenSequence& g = kGoldenSequences[s];
    EXPECT_TRUE(builder.Add(motions[s], g.label, g.subject, g.source).ok());
  }
  return builder;
}

std::string GoldenBytes() {
  absl::StatusOr<std::string> bytes = GoldenBuilder().Serialize();
  EXPECT_TRUE(bytes.ok()) << bytes.status();
  return *std::move(bytes);
}

std::string GoldenPath() { return testing::TestDataDir() + "/golden/db_v1.pcdb"; }

void ExpectSameRaw(const RawSkeleton& got, const RawSkeleton& want) {
  EXPECT_EQ(got.name, want.name);
  EXPECT_EQ(got.units.length_to_m, want.units.length_to_m);
  EXPECT_EQ(got.units.angles_in_degrees, want.units.angles_in_degrees);
  ASSERT_EQ(got.joints.size(), want.joints.size());
  for (size_t j = 0; j < want.joints.size(); ++j) {
    SCOPED_TRACE(want.joints[j].name);
    const RawJoint& a = got.joints[j];
    const RawJoint& b = want.joints[j];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.parent, b.parent);
    EXPECT_EQ(a.offset_m, b.offset_m);
    EXPECT_EQ(a.pre_rotation.coeffs(), b.pre_rotation.coeffs());
    EXPECT_EQ(a.rotation_order, b.rotation_order);
    ASSERT_EQ(a.dofs.size(), b.dofs.size());
    for (size_t d = 0; d < b.dofs.size(); ++d) {
      EXPECT_EQ(a.dofs[d].type, b.dofs[d].type);
      EXPECT_EQ(a.dofs[d].limit_min, b.dofs[d].limit_min);
      EXPECT_EQ(a.dofs[d].limit_max, b.dofs[d].limit_max);
    }
    ASSERT_EQ(a.asf.has_value(), b.asf.has_value());
    if (b.asf) {
      EXPECT_EQ(a.asf->id, b.asf->id);
      EXPECT_EQ(a.asf->direction, b.asf->direction);
      EXPECT_EQ(a.asf->length_m, b.asf->length_m);
      EXPECT_EQ(a.asf->axis_rad, b.asf->axis_rad);
      EXPECT_EQ(a.asf->axis_order, b.asf->axis_order);
    }
  }
  ASSERT_EQ(got.end_sites.size(), want.end_sites.size());
  for (size_t e = 0; e < want.end_sites.size(); ++e) {
    EXPECT_EQ(got.end_sites[e].name, want.end_sites[e].name);
    EXPECT_EQ(got.end_sites[e].parent, want.end_sites[e].parent);
    EXPECT_EQ(got.end_sites[e].offset_m, want.end_sites[e].offset_m);
  }
}

void ExpectGoldenContent(const MotionDatabase& db) {
  EXPECT_EQ(db.format_version(), 1u);
  EXPECT_EQ(db.num_dofs(), kGoldenDofs);
  EXPECT_EQ(db.num_frames(), kGoldenFrames);
  ASSERT_EQ(db.num_sequences(), 3);
  ASSERT_EQ(db.num_skeletons(), 2);
  ExpectSameRaw(db.skeleton(0).raw(), GoldenSkeleton("golden_a", 1.0).raw());
  ExpectSameRaw(db.skeleton(1).raw(), GoldenSkeleton("golden_b", 1.1).raw());
  EXPECT_EQ(db.dof_names(), GoldenSkeleton("golden_a", 1.0).dof_names());
  int64_t first = 0;
  for (int s = 0; s < 3; ++s) {
    const GoldenSequence& g = kGoldenSequences[s];
    const SequenceInfo& seq = db.sequence(s);
    EXPECT_EQ(seq.name, g.name);
    EXPECT_EQ(seq.label, g.label);
    EXPECT_EQ(seq.subject, g.subject);
    EXPECT_EQ(seq.source, g.source);
    EXPECT_EQ(seq.skeleton_index, g.skeleton);
    EXPECT_EQ(seq.fps, g.fps);
    EXPECT_EQ(seq.first_frame, first);
    EXPECT_EQ(seq.num_frames, g.frames);
    EXPECT_EQ(db.FindSequence(g.name), s);
    for (int f = 0; f < g.frames; ++f) {
      const std::span<const float> pose = db.frame(first + f);
      ASSERT_EQ(pose.size(), static_cast<size_t>(kGoldenDofs));
      for (int d = 0; d < kGoldenDofs; ++d) EXPECT_EQ(pose[d], GoldenValue(s, f, d));
    }
    first += g.frames;
  }
  EXPECT_EQ(db.FindSequence("missing"), std::nullopt);
}

// Little-endian field access on a file image.
template <typename T>
void Poke(std::string& bytes, size_t at, T value) {
  ASSERT_LE(at + sizeof(T), bytes.size());
  std::memcpy(bytes.data() + at, &value, sizeof(T));
}
template <typename T>
T Peek(const std::string& bytes, size_t at) {
  T value;
  std::memcpy(&value, bytes.data() + at, sizeof(T));
  return value;
}
void FixChecksum(std::string& bytes) {
  const uint64_t sum =
      pcdb::DatabaseChecksum({reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size()});
  Poke<uint64_t>(bytes, pcdb::kOffChecksum, sum);
}

std::string ErrorOf(std::string bytes) {
  absl::StatusOr<MotionDatabase> db = MotionDatabase::FromBytes(std::move(bytes), "db.pcdb");
  EXPECT_FALSE(db.ok());
  EXPECT_EQ(db.status().code(), absl::StatusCode::kInvalidArgument) << db.status();
  return std::string(db.status().message());
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(::testing::TempDir()) / name).string();
}

// ---------------------------------------------------------------------------------------------
// The checksum is plain XXH64, checked against the reference's published values.

TEST(DatabaseChecksumTest, Xxh64MatchesReferenceVectors) {
  auto hash = [](std::string_view s) {
    return pcdb::Xxh64Of({reinterpret_cast<const unsigned char*>(s.data()), s.size()});
  };
  EXPECT_EQ(hash(""), 0xEF46DB3751D8E999ULL);
  EXPECT_EQ(hash("a"), 0xD24EC4F1A98C6E5BULL);
  EXPECT_EQ(hash("abc"), 0x44BC2CF5AD770999ULL);
  EXPECT_EQ(hash("12345678"), 0xD2D02F08CF7CFD4AULL);
  EXPECT_EQ(hash("1234567890123456789012345678901"), 0x8F367CB873A5376EULL);
  EXPECT_EQ(hash("12345678901234567890123456789012"), 0x40FD1AA52D98274CULL);
  EXPECT_EQ(hash("The quick brown fox jumps over the lazy dog"), 0x0B242D361FDA71BCULL);
}

TEST(DatabaseChecksumTest, StreamingInAnyPiecesEqualsOneShot) {
  std::string data(1000, '\0');
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<char>((i * 131 + 7) % 256);
  const auto* p = reinterpret_cast<const unsigned char*>(data.data());
  const uint64_t whole = pcdb::Xxh64Of({p, data.size()});
  for (size_t piece : {1u, 3u, 7u, 31u, 32u, 33u, 100u}) {
    pcdb::Xxh64 hash;
    for (size_t at = 0; at < data.size(); at += piece) {
      hash.Update(p + at, std::min(piece, data.size() - at));
    }
    EXPECT_EQ(hash.Digest(), whole) << "piece " << piece;
  }
}

TEST(DatabaseChecksumTest, IgnoresOnlyTheChecksumField) {
  std::string bytes = GoldenBytes();
  std::string zeroed = bytes;
  Poke<uint64_t>(zeroed, pcdb::kOffChecksum, 0);
  EXPECT_EQ(Peek<uint64_t>(bytes, pcdb::kOffChecksum),
            pcdb::Xxh64Of({reinterpret_cast<const unsigned char*>(zeroed.data()), zeroed.size()}));
}

// ---------------------------------------------------------------------------------------------
// Builder: invalid input first.

Motion SmallMotion(const std::string& name, const Skeleton& skeleton, int frames, uint32_t seed) {
  Motion m;
  m.name = name;
  m.skeleton = skeleton;
  m.fps = 120.0;
  for (int f = 0; f < frames; ++f) {
    const std::vector<double> pose = testing::RandomPose(skeleton, seed + f);
    m.poses.insert(m.poses.end(), pose.begin(), pose.end());
  }
  return m;
}

TEST(MotionDatabaseBuilderTest, RefusesEmptyMotion) {
  MotionDatabaseBuilder builder;
  Motion m = SmallMotion("empty", GoldenSkeleton("a", 1.0), 0, 1);
  EXPECT_THAT(builder.Add(m, "walk", "S1").message(),
              HasSubstr("sequence 'empty': the motion has no frames"));
  EXPECT_EQ(builder.num_sequences(), 0);
}

TEST(MotionDatabaseBuilderTest, RefusesEmptyName) {
  MotionDatabaseBuilder builder;
  EXPECT_THAT(builder.Add(SmallMotion("", GoldenSkeleton("a", 1.0), 2, 1), "", "").message(),
              HasSubstr("the name is empty"));
}

TEST(MotionDatabaseBuilderTest, RefusesPartialFrame) {
  MotionDatabaseBuilder builder;
  Motion m = SmallMotion("partial", GoldenSkeleton("a", 1.0), 2, 1);
  m.poses.pop_back();
  EXPECT_THAT(builder.Add(m, "", "").message(),
              HasSubstr("sequence 'partial': 23 pose values are not a multiple of 12 DOFs"));
}

TEST(MotionDatabaseBuilderTest, RefusesBadFps) {
  MotionDatabaseBuilder builder;
  Motion m = SmallMotion("slow", GoldenSkeleton("a", 1.0), 2, 1);
  for (double fps : {0.0, -30.0, std::nan(""), kInf}) {
    m.fps = fps;
    EXPECT_THAT(builder.Add(m, "", "").message(), HasSubstr("is not positive and finite"));
  }
}

TEST(MotionDatabaseBuilderTest, RefusesNonFiniteOrOutOfFloatRangeValues) {
  MotionDatabaseBuilder builder;
  Motion m = SmallMotion("nan", GoldenSkeleton("a", 1.0), 3, 1);
  m.poses[12 + 4] = std::nan("");
  EXPECT_THAT(builder.Add(m, "", "").message(),
              HasSubstr("sequence 'nan': frame 1 DOF 'root.ry' is nan"));
  m.poses[12 + 4] = 1e300;
  EXPECT_THAT(builder.Add(m, "", "").message(), HasSubstr("not a finite float32 value"));
}

TEST(MotionDatabaseBuilderTest, RefusesDuplicateNames) {
  MotionDatabaseBuilder builder;
  const Skeleton skeleton = GoldenSkeleton("a", 1.0);
  ASSERT_TRUE(builder.Add(SmallMotion("walk", skeleton, 2, 1), "", "").ok());
  EXPECT_THAT(builder.Add(SmallMotion("walk", skeleton, 3, 2), "", "").message(),
              HasSubstr("sequence 'walk': a sequence with this name is already in the database"));
  EXPECT_EQ(builder.num_sequences(), 1);
  EXPECT_EQ(builder.num_frames(), 2);
}

TEST(MotionDatabaseBuilderTest, RefusesOtherTopologyNamingTheJoint) {
  MotionDatabaseBuilder builder;
  ASSERT_TRUE(builder.Add(SmallMotion("first", GoldenSkeleton("a", 1.0), 2, 1), "", "").ok());

  RawSkeleton renamed = GoldenRawSkeleton("b", 1.0);
  renamed.joints[3].name = "right_hip";
  absl::StatusOr<Skeleton> s = BuildSkeleton(renamed);
  ASSERT_TRUE(s.ok());
  EXPECT_THAT(builder.Add(SmallMotion("renamed", *s, 2, 1), "", "").message(),
              HasSubstr("sequence 'renamed': skeleton topology differs from the database's: "
                        "joint 3 is 'rhip' here but 'right_hip' in the other skeleton"));

  RawSkeleton fewer_dofs = GoldenRawSkeleton("c", 1.0);
  fewer_dofs.joints[2].dofs.push_back({DofType::kRz});
  s = BuildSkeleton(fewer_dofs);
  ASSERT_TRUE(s.ok());
  EXPECT_THAT(builder.Add(SmallMotion("knee", *s, 2, 1), "", "").message(),
              HasSubstr("sequence 'knee': skeleton topology differs from the database's: "
                        "joint 'lknee' has DOFs"));
  EXPECT_EQ(builder.num_sequences(), 1);
}

TEST(MotionDatabaseBuilderTest, SerializeOfEmptyBuilderFails) {
  MotionDatabaseBuilder builder;
  EXPECT_FALSE(builder.Serialize().ok());
  EXPECT_FALSE(builder.WriteFile(TempPath("never.pcdb")).ok());
  EXPECT_FALSE(std::filesystem::exists(TempPath("never.pcdb")));
}

TEST(MotionDatabaseBuilderTest, StoresIdenticalSkeletonsOnce) {
  MotionDatabaseBuilder builder;
  ASSERT_TRUE(builder.Add(SmallMotion("a", GoldenSkeleton("s", 1.0), 2, 1), "", "").ok());
  ASSERT_TRUE(builder.Add(SmallMotion("b", GoldenSkeleton("s", 1.0), 2, 2), "", "").ok());
  ASSERT_TRUE(builder.Add(SmallMotion("c", GoldenSkeleton("s", 1.5), 2, 3), "", "").ok());
  // Differs only in one limit: not identical.
  RawSkeleton limit = GoldenRawSkeleton("s", 1.0);
  limit.joints[2].dofs[0].limit_max = 2.5000001;
  ASSERT_TRUE(builder.Add(SmallMotion("d", *BuildSkeleton(limit), 2, 4), "", "").ok());
  ASSERT_TRUE(builder.Add(SmallMotion("e", GoldenSkeleton("s", 1.5), 2, 5), "", "").ok());
  absl::StatusOr<std::string> bytes = builder.Serialize();
  ASSERT_TRUE(bytes.ok());
  absl::StatusOr<MotionDatabase> db = MotionDatabase::FromBytes(*bytes);
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_EQ(db->num_skeletons(), 3);
  EXPECT_EQ(db->sequence(0).skeleton_index, 0);
  EXPECT_EQ(db->sequence(1).skeleton_index, 0);
  EXPECT_EQ(db->sequence(2).skeleton_index, 1);
  EXPECT_EQ(db->sequence(3).skeleton_index, 2);
  EXPECT_EQ(db->sequence(4).skeleton_index, 1);
  EXPECT_EQ(db->sequence_skeleton(4).joint(1).offset_m, Eigen::Vector3d(0.1, -0.05, 0.0) * 1.5);
}

// ---------------------------------------------------------------------------------------------
// Golden file of format v1.

TEST(MotionDatabaseGoldenTest, GoldenFileV1) {
  const std::string bytes = GoldenBytes();
  if (const char* env = std::getenv("POSECAST_REGENERATE_GOLDEN"); env && std::string(env) == "1") {
    std::filesystem::create_directories(std::filesystem::path(GoldenPath()).parent_path());
    ASSERT_TRUE(GoldenBuilder().WriteFile(GoldenPath()).ok());
    GTEST_SKIP() << "rewrote " << GoldenPath();
  }
  absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(GoldenPath());
  ASSERT_TRUE(db.ok()) << db.status();
  ExpectGoldenContent(*db);
  // Format stability: today's writer produces the committed bytes.
  absl::StatusOr<std::string> committed = ReadFileBytes(GoldenPath());
  ASSERT_TRUE(committed.ok());
  EXPECT_LT(committed->size(), 64u * 1024u);
  EXPECT_TRUE(*committed == bytes)
      << "serializing the golden construction no longer reproduces " << GoldenPath()
      << "; a format change needs a new version (see docs/database-format.md)";
}

TEST(MotionDatabaseGoldenTest, SerializeIsDeterministicAndMatchesWriteFile) {
  const std::string a = GoldenBytes();
  const std::string b = GoldenBytes();
  EXPECT_TRUE(a == b);
  const std::string path = TempPath("golden_copy.pcdb");
  ASSERT_TRUE(GoldenBuilder().WriteFile(path).ok());
  absl::StatusOr<std::string> written = ReadFileBytes(path);
  ASSERT_TRUE(written.ok());
  EXPECT_TRUE(*written == a);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp." + std::to_string(::getpid())));
}

TEST(MotionDatabaseGoldenTest, LayoutIsAsDocumented) {
  const std::string bytes = GoldenBytes();
  EXPECT_EQ(bytes.substr(0, 8), std::string("PCDB\r\n\x1a\n", 8));
  EXPECT_EQ(Peek<uint32_t>(bytes, 8), 1u);
  EXPECT_EQ(Peek<uint32_t>(bytes, 12), 128u);
  EXPECT_EQ(Peek<uint32_t>(bytes, 16), 0u);
  EXPECT_EQ(Peek<uint32_t>(bytes, 20), 12u);
  EXPECT_EQ(Peek<uint64_t>(bytes, 24), 10u);
  EXPECT_EQ(Peek<uint32_t>(bytes, 32), 3u);
  EXPECT_EQ(Peek<uint32_t>(bytes, 36), 2u);
  EXPECT_EQ(Peek<uint64_t>(bytes, 40), 128u);  // string table right after the header
  const uint64_t skeletons = Peek<uint64_t>(bytes, 56);
  EXPECT_EQ(skeletons % 8, 0u);
  EXPECT_EQ(Peek<uint64_t>(bytes, 64), 2u * (32 + 5 * 136 + 12 * 24 + 2 * 40));
  EXPECT_EQ(Peek<uint64_t>(bytes, 80), 3u * 64);
  const uint64_t poses = Peek<uint64_t>(bytes, 88);
  EXPECT_EQ(poses % 64, 0u);
  EXPECT_EQ(Peek<uint64_t>(bytes, 96), 10u * 12 * 4);
  EXPECT_EQ(Peek<uint64_t>(bytes, 104), bytes.size());
  EXPECT_EQ(Peek<uint64_t>(bytes, 112), 0u);
  EXPECT_EQ(Peek<float>(bytes, poses + 4 * (12 * 5 + 3)), GoldenValue(1, 0, 3));
}

// ---------------------------------------------------------------------------------------------
// Corrupt files: every check, with its message.

class MotionDatabaseCorruptionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    bytes_ = GoldenBytes();
    strings_ = Peek<uint64_t>(bytes_, 40);
    skeletons_ = Peek<uint64_t>(bytes_, 56);
    sequences_ = Peek<uint64_t>(bytes_, 72);
    poses_ = Peek<uint64_t>(bytes_, 88);
  }
  size_t Sequence(int k, size_t field) const { return sequences_ + 64 * k + field; }
  // Skeleton 1 starts after skeleton 0's 5 joints, 12 DOFs and 2 end sites.
  size_t Skeleton1() const { return skeletons_ + 32 + 5 * 136 + 12 * 24 + 2 * 40; }
  size_t Joint(size_t skeleton, int j, size_t field) const {
    return skeleton + 32 + 136 * j + field;
  }

  std::string bytes_;
  uint64_t strings_ = 0, skeletons_ = 0, sequences_ = 0, poses_ = 0;
};

TEST_F(MotionDatabaseCorruptionTest, BadMagic) {
  bytes_[1] = 'X';
  EXPECT_THAT(ErrorOf(bytes_),
              StartsWith("db.pcdb: offset 0: bad magic \"PXDB\\x0d\\x0a\\x1a\\x0a\""));
  EXPECT_THAT(ErrorOf("hello"), HasSubstr("not a posecast motion database"));
}

TEST_F(MotionDatabaseCorruptionTest, TextModeMangledMagic) {
  std::string mangled = bytes_;
  mangled.erase(4, 1);  // "\r\n" became "\n"
  EXPECT_THAT(ErrorOf(mangled), HasSubstr("transferred in text mode"));
}

TEST_F(MotionDatabaseCorruptionTest, UnsupportedVersion) {
  Poke<uint32_t>(bytes_, 8, 2);
  EXPECT_EQ(ErrorOf(bytes_),
            "db.pcdb: offset 8: unsupported format version 2 (this build reads version 1)");
}

TEST_F(MotionDatabaseCorruptionTest, HeaderSize) {
  Poke<uint32_t>(bytes_, 12, 64);
  EXPECT_THAT(ErrorOf(bytes_), StartsWith("db.pcdb: offset 12: header size 64, expected 128"));
}

TEST_F(MotionDatabaseCorruptionTest, UnknownFlagsAndReserved) {
  std::string flags = bytes_;
  Poke<uint32_t>(flags, 16, 4);
  EXPECT_THAT(ErrorOf(flags), StartsWith("db.pcdb: offset 16: unknown flags 0x00000004"));
  Poke<uint64_t>(bytes_, 112, 1);
  EXPECT_THAT(ErrorOf(bytes_), StartsWith("db.pcdb: offset 112: reserved field is not zero"));
}

TEST_F(MotionDatabaseCorruptionTest, TruncatedAtEveryLength) {
  for (size_t length = 0; length < bytes_.size(); ++length) {
    const std::string message = ErrorOf(bytes_.substr(0, length));
    EXPECT_THAT(message, HasSubstr("file truncated")) << "length " << length;
  }
  EXPECT_EQ(ErrorOf(""),
            "db.pcdb: offset 0: file truncated: 0 bytes, but the header alone has 128");
  EXPECT_EQ(ErrorOf(bytes_.substr(0, 100)),
            "db.pcdb: offset 100: file truncated: 100 bytes, but the header alone has 128");
  EXPECT_EQ(ErrorOf(bytes_.substr(0, 1000)),
            absl::StrCat("db.pcdb: offset 104: file truncated: the header says ", bytes_.size(),
                         " bytes, the file has 1000"));
}

TEST_F(MotionDatabaseCorruptionTest, TrailingData) {
  EXPECT_THAT(ErrorOf(bytes_ + "x"), HasSubstr("offset 104: the header says"));
  EXPECT_THAT(ErrorOf(bytes_ + "x"), HasSubstr("(trailing data)"));
}

TEST_F(MotionDatabaseCorruptionTest, FlippedByteFailsTheChecksum) {
  for (size_t at : {size_t{poses_}, size_t{poses_ + 17}, bytes_.size() - 1, size_t{strings_ + 2},
                    size_t{pcdb::kOffChecksum + 3}}) {
    std::string flipped = bytes_;
    flipped[at] = static_cast<char>(flipped[at] ^ 0x10);
    EXPECT_THAT(ErrorOf(flipped), StartsWith("db.pcdb: offset 120: checksum mismatch: stored 0x"))
        << "byte " << at;
  }
}

TEST_F(MotionDatabaseCorruptionTest, FixedUpChecksumMakesAnEditLoad) {
  // Proves the documented checksum definition: an edited pose loads once the field is redone.
  Poke<float>(bytes_, poses_, 42.5f);
  FixChecksum(bytes_);
  absl::StatusOr<MotionDatabase> db = MotionDatabase::FromBytes(bytes_);
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_EQ(db->frame(0)[0], 42.5f);
}

TEST_F(MotionDatabaseCorruptionTest, SectionOutsideTheFile) {
  std::string past_end = bytes_;
  Poke<uint64_t>(past_end, 40, bytes_.size() + 8);
  EXPECT_THAT(ErrorOf(past_end), StartsWith("db.pcdb: offset 40: section 'string table' [offset "));
  EXPECT_THAT(ErrorOf(past_end), HasSubstr("lies outside the file"));

  std::string huge = bytes_;
  Poke<uint64_t>(huge, 96, ~uint64_t{0});
  EXPECT_THAT(ErrorOf(huge), StartsWith("db.pcdb: offset 88: section 'poses'"));

  std::string in_header = bytes_;
  Poke<uint64_t>(in_header, 72, 64);
  EXPECT_THAT(ErrorOf(in_header), StartsWith("db.pcdb: offset 72: section 'sequences'"));
}

TEST_F(MotionDatabaseCorruptionTest, MisalignedAndOverlappingSections) {
  std::string misaligned = bytes_;
  Poke<uint64_t>(misaligned, 88, poses_ - 8);
  EXPECT_THAT(ErrorOf(misaligned), HasSubstr("offset 88: section 'poses' offset"));
  EXPECT_THAT(ErrorOf(misaligned), HasSubstr("is not a multiple of 64"));

  std::string overlap = bytes_;
  Poke<uint64_t>(overlap, 72, skeletons_ + 8);
  EXPECT_THAT(ErrorOf(overlap),
              HasSubstr("offset 72: section 'sequences' at " + std::to_string(skeletons_ + 8) +
                        " overlaps section 'skeletons'"));
}

TEST_F(MotionDatabaseCorruptionTest, InconsistentCounts) {
  std::string frames = bytes_;
  Poke<uint64_t>(frames, 24, 11);
  EXPECT_EQ(ErrorOf(frames),
            "db.pcdb: offset 24: num_frames 11 exceeds the poses section (480 bytes hold 10 "
            "frames of 12 float32 DOFs)");

  std::string fewer = bytes_;
  Poke<uint64_t>(fewer, 24, 9);
  EXPECT_THAT(ErrorOf(fewer), StartsWith("db.pcdb: offset 96: poses section size 480 is not"));

  std::string sequences = bytes_;
  Poke<uint32_t>(sequences, 32, 4);
  EXPECT_THAT(ErrorOf(sequences),
              StartsWith("db.pcdb: offset 80: sequences section size 192 does not match "
                         "num_sequences 4"));

  std::string no_skeletons = bytes_;
  Poke<uint32_t>(no_skeletons, 36, 0);
  EXPECT_THAT(ErrorOf(no_skeletons), StartsWith("db.pcdb: offset 36: num_skeletons 0"));

  std::string dofs = bytes_;
  Poke<uint32_t>(dofs, 20, 0);
  EXPECT_THAT(ErrorOf(dofs), StartsWith("db.pcdb: offset 20: num_dofs 0 is out of range"));

  std::string last_short = bytes_;
  Poke<uint64_t>(last_short, Sequence(2, 56), 1);
  EXPECT_EQ(ErrorOf(last_short), "db.pcdb: offset 24: num_frames 10 but the sequences cover 9");
}

TEST_F(MotionDatabaseCorruptionTest, SequenceRecords) {
  std::string gap = bytes_;
  Poke<uint64_t>(gap, Sequence(1, 48), 6);
  EXPECT_EQ(ErrorOf(gap), absl::StrCat("db.pcdb: offset ", Sequence(1, 48),
                                       ": sequence 1 'run_02': first_frame 6, expected 5 "
                                       "(sequences are stored contiguously, in order)"));

  std::string beyond = bytes_;
  Poke<uint64_t>(beyond, Sequence(2, 56), 3);
  EXPECT_EQ(ErrorOf(beyond), absl::StrCat("db.pcdb: offset ", Sequence(2, 56),
                                          ": sequence 2 'idle': frames [8, 11) exceed the "
                                          "database's num_frames 10"));

  std::string zero = bytes_;
  Poke<uint64_t>(zero, Sequence(0, 56), 0);
  EXPECT_THAT(ErrorOf(zero), HasSubstr("sequence 0 'walk_01': num_frames 0 is out of range"));

  std::string skeleton = bytes_;
  Poke<uint32_t>(skeleton, Sequence(2, 32), 2);
  EXPECT_EQ(ErrorOf(skeleton), absl::StrCat("db.pcdb: offset ", Sequence(2, 32),
                                            ": sequence 2 'idle': skeleton index 2 is out of "
                                            "range (2 skeletons)"));

  std::string unused = bytes_;
  Poke<uint32_t>(unused, Sequence(1, 32), 0);
  EXPECT_EQ(ErrorOf(unused), "db.pcdb: offset 36: skeleton 1 is used by no sequence");

  std::string fps = bytes_;
  Poke<double>(fps, Sequence(0, 40), std::nan(""));
  EXPECT_THAT(ErrorOf(fps), HasSubstr("sequence 0 'walk_01': fps nan is not positive"));

  std::string name = bytes_;
  Poke<uint32_t>(name, Sequence(1, 4), 1u << 30);
  EXPECT_THAT(ErrorOf(name), StartsWith(absl::StrCat("db.pcdb: offset ", Sequence(1, 0),
                                                     ": sequence 1 name [offset ")));
  EXPECT_THAT(ErrorOf(name), HasSubstr("lies outside the string table"));

  std::string duplicate = bytes_;
  Poke<uint64_t>(duplicate, Sequence(2, 0), Peek<uint64_t>(bytes_, Sequence(0, 0)));
  EXPECT_EQ(ErrorOf(duplicate), absl::StrCat("db.pcdb: offset ", Sequence(2, 0),
                                             ": sequence 2 'walk_01': the name repeats "
                                             "sequence 0"));

  std::string empty = bytes_;
  Poke<uint32_t>(empty, Sequence(1, 4), 0);
  EXPECT_THAT(ErrorOf(empty), HasSubstr("sequence 1 '' has an empty name"));
}

TEST_F(MotionDatabaseCorruptionTest, SkeletonRecords) {
  std::string dofs = bytes_;
  Poke<uint32_t>(dofs, skeletons_ + 24, 13);
  EXPECT_EQ(ErrorOf(dofs), absl::StrCat("db.pcdb: offset ", skeletons_ + 24,
                                        ": skeleton 0 has 13 DOFs but the header says 12"));

  std::string joints = bytes_;
  Poke<uint32_t>(joints, skeletons_ + 16, 1000000);
  EXPECT_THAT(ErrorOf(joints), HasSubstr("skeleton 0: 1000000 joints, 12 DOFs and 2 end sites"));

  std::string order = bytes_;
  Poke<uint8_t>(order, Joint(skeletons_, 2, 12), 9);
  EXPECT_THAT(ErrorOf(order), HasSubstr("skeleton 0 joint 2: rotation order 9 is not in 0..5"));

  std::string joint_dofs = bytes_;
  Poke<uint8_t>(joint_dofs, Joint(skeletons_, 2, 13), 2);
  EXPECT_THAT(ErrorOf(joint_dofs), HasSubstr("skeleton 0 says 12 DOFs but its joints have 13"));

  std::string parent = bytes_;
  Poke<int32_t>(parent, Joint(skeletons_, 2, 8), 3);
  EXPECT_THAT(ErrorOf(parent),
              HasSubstr("skeleton 0 joint 2 'lknee' has parent 3; joints must be stored "
                        "depth-first"));

  std::string quaternion = bytes_;
  Poke<double>(quaternion, Joint(skeletons_, 1, 40), 2.0);
  EXPECT_THAT(ErrorOf(quaternion),
              HasSubstr(absl::StrCat("offset ", skeletons_,
                                     ": skeleton 0: skeleton 'golden_a': joint 1 'lhip': "
                                     "pre_rotation is not a unit quaternion")));

  std::string dof_type = bytes_;
  const size_t lknee_dof = Skeleton1() + 32 + 5 * 136 + 9 * 24;
  Poke<uint8_t>(dof_type, lknee_dof, static_cast<uint8_t>(DofType::kRy));
  EXPECT_THAT(ErrorOf(dof_type),
              HasSubstr(absl::StrCat("offset ", Skeleton1(),
                                     ": skeleton 1: topology differs from skeleton 0: joint "
                                     "'lknee' has DOFs")));

  std::string bad_type = bytes_;
  Poke<uint8_t>(bad_type, lknee_dof, 6);
  EXPECT_THAT(ErrorOf(bad_type), HasSubstr("joint 'lknee': DOF type 6 is not in 0..5"));

  std::string joint_name = bytes_;
  Poke<uint32_t>(joint_name, Joint(Skeleton1(), 4, 0), 1u << 31);
  EXPECT_THAT(ErrorOf(joint_name), HasSubstr("skeleton 1 joint 4 name [offset 2147483648"));

  std::string asf = bytes_;
  Poke<uint8_t>(asf, Joint(skeletons_, 3, 14), 2);
  EXPECT_THAT(ErrorOf(asf), HasSubstr("skeleton 0 joint 3: ASF flag 2"));

  std::string site = bytes_;
  const size_t site0 = skeletons_ + 32 + 5 * 136 + 12 * 24;
  Poke<int32_t>(site, site0 + 8, 7);
  EXPECT_THAT(ErrorOf(site), HasSubstr("end site 'ltoe' has parent index 7 out of range"));

  std::string units = bytes_;
  Poke<double>(units, skeletons_ + 8, -1.0);
  EXPECT_THAT(ErrorOf(units), HasSubstr("skeleton 0: length unit -1 is not positive"));
}

// ---------------------------------------------------------------------------------------------
// Valid files.

TEST(MotionDatabaseTest, OpenReportsMissingAndNonRegularFiles) {
  absl::StatusOr<MotionDatabase> missing = MotionDatabase::Open(TempPath("no_such.pcdb"));
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("no_such.pcdb: cannot open"));
  absl::StatusOr<MotionDatabase> dir = MotionDatabase::Open(::testing::TempDir());
  EXPECT_THAT(dir.status().message(), HasSubstr("not a regular file"));
  const std::string empty = TempPath("empty.pcdb");
  { std::ofstream(empty, std::ios::binary); }
  EXPECT_EQ(MotionDatabase::Open(empty).status().message(),
            empty + ": offset 0: file truncated: 0 bytes, but the header alone has 128");
}

TEST(MotionDatabaseTest, OpenErrorsNameThePath) {
  std::string bytes = GoldenBytes();
  Poke<uint64_t>(bytes, 24, 11);
  const std::string path = TempPath("corrupt.pcdb");
  ASSERT_TRUE(WriteFileBytes(path, bytes).ok());
  EXPECT_THAT(MotionDatabase::Open(path).status().message(),
              StartsWith(path + ": offset 24: num_frames 11 exceeds"));
}

TEST(MotionDatabaseTest, WriteOpenRoundTripOfManySequences) {
  const Skeleton base = testing::RandomSkeleton(7, 14);
  std::vector<Skeleton> variants = {base};
  for (double scale : {0.9, 1.2}) {
    RawSkeleton raw = base.raw();
    raw.name = absl::StrCat(raw.name, "_", scale);
    for (RawJoint& j : raw.joints) j.offset_m *= scale;
    variants.push_back(*BuildSkeleton(raw));
  }
  std::mt19937 rng(99);
  std::vector<Motion> motions;
  MotionDatabaseBuilder builder;
  for (int s = 0; s < 40; ++s) {
    const int frames = std::uniform_int_distribution<int>(1, 60)(rng);
    Motion m = SmallMotion(absl::StrCat("seq_", s), variants[s % 3], frames, 1000 * s);
    m.fps = s % 2 == 0 ? 120.0 : 29.97;
    ASSERT_TRUE(builder
                    .Add(m, s % 4 == 0 ? "" : "walk", absl::StrCat("S", s % 5),
                         absl::StrCat("data/", s, ".amc"))
                    .ok());
    motions.push_back(std::move(m));
  }
  const std::string path = TempPath("round_trip.pcdb");
  ASSERT_TRUE(builder.WriteFile(path).ok());
  absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(path);
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_EQ(db->num_sequences(), 40);
  EXPECT_EQ(db->num_skeletons(), 3);
  EXPECT_EQ(db->num_dofs(), base.num_dofs());
  EXPECT_EQ(db->num_frames(), builder.num_frames());
  EXPECT_EQ(reinterpret_cast<uintptr_t>(db->all_poses().data()) % 64, 0u);
  ASSERT_EQ(db->all_poses().size(), static_cast<size_t>(db->num_frames() * db->num_dofs()));

  int64_t first = 0;
  for (int s = 0; s < 40; ++s) {
    SCOPED_TRACE(s);
    const Motion& want = motions[s];
    const SequenceInfo& seq = db->sequence(s);
    EXPECT_EQ(seq.name, want.name);
    EXPECT_EQ(seq.label, s % 4 == 0 ? "" : "walk");
    EXPECT_EQ(seq.subject, absl::StrCat("S", s % 5));
    EXPECT_EQ(seq.source, absl::StrCat("data/", s, ".amc"));
    EXPECT_EQ(seq.fps, want.fps);
    EXPECT_EQ(seq.first_frame, first);
    EXPECT_EQ(seq.num_frames, want.num_frames());
    EXPECT_EQ(seq.skeleton_index, s % 3);
    EXPECT_EQ(db->FindSequence(want.name), s);
    ExpectSameRaw(db->sequence_skeleton(s).raw(), want.skeleton.raw());
    // frame() and sequence_poses() point into the one mapping.
    EXPECT_EQ(db->sequence_poses(s).data(), db->all_poses().data() + first * db->num_dofs());
    EXPECT_EQ(db->frame(first).data(), db->sequence_poses(s).data());

    const Motion got = db->ExtractMotion(s);
    EXPECT_EQ(got.name, want.name);
    EXPECT_EQ(got.fps, want.fps);
    ASSERT_EQ(got.poses.size(), want.poses.size());
    for (size_t i = 0; i < want.poses.size(); ++i) {
      ASSERT_EQ(got.poses[i], static_cast<double>(static_cast<float>(want.poses[i])));
    }
    first += want.num_frames();
  }
}

TEST(MotionDatabaseTest, FromBytesEqualsOpen) {
  absl::StatusOr<MotionDatabase> db = MotionDatabase::FromBytes(GoldenBytes(), "golden");
  ASSERT_TRUE(db.ok()) << db.status();
  ExpectGoldenContent(*db);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(db->all_poses().data()) % 64, 0u);
  // Moving keeps the views valid (they point into the pimpl's storage).
  MotionDatabase moved = *std::move(db);
  ExpectGoldenContent(moved);
}

TEST(MotionDatabaseTest, AddAllAppendsAndEqualsDirectConstruction) {
  absl::StatusOr<MotionDatabase> golden = MotionDatabase::FromBytes(GoldenBytes());
  ASSERT_TRUE(golden.ok());
  Motion extra = SmallMotion("extra", GoldenSkeleton("golden_b", 1.1), 4, 3);
  for (double& v : extra.poses) v = static_cast<float>(v);

  MotionDatabaseBuilder appended;
  ASSERT_TRUE(appended.AddAll(*golden).ok());
  ASSERT_TRUE(appended.Add(extra, "jump", "S03").ok());

  MotionDatabaseBuilder direct = GoldenBuilder();
  ASSERT_TRUE(direct.Add(extra, "jump", "S03").ok());
  EXPECT_TRUE(*appended.Serialize() == *direct.Serialize());
  EXPECT_EQ(appended.num_sequences(), 4);
  EXPECT_EQ(appended.num_frames(), 14);
}

TEST(MotionDatabaseTest, AddAllRefusesDuplicatesOrOtherTopologyAndAddsNothing) {
  absl::StatusOr<MotionDatabase> golden = MotionDatabase::FromBytes(GoldenBytes());
  ASSERT_TRUE(golden.ok());
  MotionDatabaseBuilder builder;
  ASSERT_TRUE(builder.Add(SmallMotion("zzz", GoldenSkeleton("a", 1.0), 2, 1), "", "").ok());
  ASSERT_TRUE(builder.Add(SmallMotion("run_02", GoldenSkeleton("a", 1.0), 2, 1), "", "").ok());
  EXPECT_THAT(builder.AddAll(*golden).message(),
              HasSubstr("sequence 'run_02': a sequence with this name is already in the database"));
  EXPECT_EQ(builder.num_sequences(), 2);

  MotionDatabaseBuilder other;
  ASSERT_TRUE(other.Add(SmallMotion("r", testing::RandomSkeleton(3, 5), 2, 1), "", "").ok());
  EXPECT_THAT(other.AddAll(*golden).message(),
              HasSubstr("sequence 'walk_01': skeleton topology differs from the database's"));
  EXPECT_EQ(other.num_sequences(), 1);
}

}  // namespace
}  // namespace posecast
