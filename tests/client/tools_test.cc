// The tools' helpers: the command line (on CLI11), BVH recording of a stream, the stick-figure PNG.
#include <cairo.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <optional>
#include <sstream>

#include "pose_recorder.h"
#include "posecast/core/bvh.h"
#include "posecast/core/procedural.h"
#include "stick_figure.h"
#include "tool_flags.h"

namespace posecast::client {
namespace {

using ::testing::HasSubstr;

// A tool's command line as the tools define theirs: --server (required), --count, --rate, --quiet.
struct TestTool {
  TestTool() : line("tool", "Does nothing.\n") {
    CLI::App& app = line.app();
    app.add_option("--server", server, "where")->type_name("HOST:PORT")->required();
    app.add_option("--count", count, "how many")->type_name("N")->transform(IntegerIn(0, 100));
    app.add_option("--rate", rate, "how fast")
        ->type_name("HZ")
        ->transform(NumberIn(0, 100))
        ->capture_default_str();
    app.add_flag("--quiet", quiet, "say less")->disable_flag_override();
  }
  // Parses `args`; the exit code when the tool would stop (help or a usage error), with what it
  // printed in out / err.
  std::optional<int> Parse(const std::vector<std::string>& args) {
    std::ostringstream o, e;
    std::optional<int> done = line.Parse(args, o, e);
    out = o.str();
    err = e.str();
    return done;
  }

  ToolCommandLine line;
  std::string server;
  std::optional<int64_t> count;
  double rate = 40.0;
  bool quiet = false;
  std::string out, err;
};

// The usage error `args` give (empty when they parse).
std::string ErrorOf(const std::vector<std::string>& args) {
  TestTool tool;
  EXPECT_EQ(tool.Parse(args), kToolExitUsage) << tool.err;
  EXPECT_EQ(tool.out, "");
  return tool.err;
}

TEST(ToolCommandLineTest, RejectsUnknownFlag) {
  EXPECT_THAT(ErrorOf({"--sever", "x"}), HasSubstr("tool: unknown flag --sever\n"));
  EXPECT_THAT(ErrorOf({"--server", "s", "--sever=x"}), HasSubstr("unknown flag --sever\n"));
}

TEST(ToolCommandLineTest, RejectsPositionalArgument) {
  EXPECT_THAT(ErrorOf({"server"}), HasSubstr("unexpected argument 'server'"));
  EXPECT_THAT(ErrorOf({"--"}), HasSubstr("unexpected argument '--'"));
}

TEST(ToolCommandLineTest, RejectsMissingValue) {
  EXPECT_THAT(ErrorOf({"--server"}), HasSubstr("--server: 1 required HOST:PORT missing"));
}

TEST(ToolCommandLineTest, RejectsValueOnSwitch) {
  EXPECT_THAT(ErrorOf({"--server", "s", "--quiet=1"}),
              HasSubstr("quiet was given a disallowed flag override"));
}

TEST(ToolCommandLineTest, RejectsBadNumbers) {
  EXPECT_THAT(ErrorOf({"--server", "s", "--count", "12x"}),
              HasSubstr("--count: expected an integer, got '12x'"));
  EXPECT_THAT(ErrorOf({"--server", "s", "--rate", "fast"}),
              HasSubstr("--rate: expected a number, got 'fast'"));
  EXPECT_THAT(ErrorOf({"--server", "s", "--count=500"}),
              HasSubstr("--count: expected a value in [0, 100], got 500"));
  EXPECT_THAT(ErrorOf({"--server", "s", "--rate=nan"}),
              HasSubstr("--rate: expected a number, got 'nan'"));
}

TEST(ToolCommandLineTest, RequireNamesTheMissingFlag) {
  EXPECT_THAT(ErrorOf({"--count", "3"}), HasSubstr("--server is required"));
}

TEST(ToolCommandLineTest, UsageErrorsPointAtHelpAndExitWithTheToolsCode) {
  EXPECT_THAT(ErrorOf({"--count", "3"}), HasSubstr("\nRun 'tool --help' for usage.\n"));
  ToolCommandLine sub("posecast-sub", "", kToolExitFailed);
  std::ostringstream out, err;
  EXPECT_EQ(sub.Parse({"--wobble"}, out, err), kToolExitFailed);
  EXPECT_EQ(err.str(),
            "posecast-sub: unknown flag --wobble\nRun 'posecast-sub --help' for usage.\n");
  std::ostringstream err2;
  EXPECT_EQ(sub.UsageError("give one of --a and --b", err2), kToolExitFailed);
  EXPECT_EQ(err2.str(),
            "posecast-sub: give one of --a and --b\nRun 'posecast-sub --help' for usage.\n");
}

TEST(ToolCommandLineTest, HelpListsEveryFlagWithItsDefault) {
  TestTool tool;
  EXPECT_EQ(tool.Parse({"--count", "x", "--help"}), 0);
  EXPECT_EQ(tool.err, "");
  EXPECT_THAT(tool.out, HasSubstr("usage: tool [OPTIONS]"));
  EXPECT_THAT(tool.out, HasSubstr("Does nothing."));
  EXPECT_THAT(tool.out, HasSubstr("--server HOST:PORT REQUIRED"));
  EXPECT_THAT(tool.out, HasSubstr("--rate HZ:[0, 100]=40"));
  EXPECT_THAT(tool.out, HasSubstr("--quiet"));
}

TEST(ToolCommandLineTest, ParsesBothSpellingsAndDefaults) {
  TestTool tool;
  EXPECT_EQ(tool.Parse({"--server", "127.0.0.1:5", "--count=7", "--quiet"}), std::nullopt)
      << tool.err;
  EXPECT_EQ(tool.server, "127.0.0.1:5");
  EXPECT_EQ(tool.count, 7);
  EXPECT_EQ(tool.rate, 40.0);
  EXPECT_TRUE(tool.quiet);
  EXPECT_TRUE(tool.line.Has("--quiet"));
  EXPECT_FALSE(tool.line.Has("--rate"));
}

TEST(ToolCommandLineTest, ALaterValueWinsAndNumbersAreReadAsWritten) {
  TestTool tool;
  EXPECT_EQ(tool.Parse({"--server", "a", "--server=b", "--count", "010", "--rate", "0.1"}),
            std::nullopt)
      << tool.err;
  EXPECT_EQ(tool.server, "b");
  EXPECT_EQ(tool.count, 10);  // decimal, not octal
  EXPECT_EQ(tool.rate, 0.1);  // the double strtod reads, bit for bit
}

TEST(ToolCommandLineTest, ConnectionFlagsDescribeTheConnection) {
  ToolCommandLine line("tool", "");
  ConnectionFlags flags;
  AddConnectionFlags(line.app(), &flags);
  std::ostringstream out, err;
  ASSERT_EQ(line.Parse({"--server", "127.0.0.1:1", "--token-file", "/nonexistent/token"}, out, err),
            std::nullopt)
      << err.str();
  EXPECT_EQ(flags.server, "127.0.0.1:1");
  EXPECT_THAT(ConnectionFromFlags(flags).status().message(), HasSubstr("/nonexistent/token"));
  flags.token_file.reset();
  absl::StatusOr<ClientOptions> plain = ConnectionFromFlags(flags);
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_EQ(plain->server, "127.0.0.1:1");
  EXPECT_FALSE(plain->tls.enabled);
}

TEST(ToolCommandLineTest, LoopbackTargets) {
  EXPECT_TRUE(IsLoopbackTarget("127.0.0.1:50051"));
  EXPECT_TRUE(IsLoopbackTarget("localhost:1"));
  EXPECT_TRUE(IsLoopbackTarget("[::1]:50051"));
  EXPECT_FALSE(IsLoopbackTarget("10.0.0.2:50051"));
  EXPECT_FALSE(IsLoopbackTarget("example.com:443"));
  EXPECT_FALSE(IsLoopbackTarget("127.0.0.1"));
}

Pose MakePose(const Skeleton& skeleton, int64_t capture_ns, double phase) {
  Pose pose;
  pose.dof_values = skeleton.RestPose();
  for (size_t d = 6; d < pose.dof_values.size(); ++d)
    pose.dof_values[d] = 0.2 * std::sin(phase + d);
  pose.times.capture_ns = capture_ns;
  return pose;
}

TEST(PoseRecorderTest, RejectsPoseOfAnotherSize) {
  PoseRecorder recorder(MakeDefaultSkeleton());
  Pose pose;
  pose.dof_values = {1.0, 2.0};
  EXPECT_FALSE(recorder.Add(pose));
  EXPECT_EQ(recorder.poses(), 0);
}

TEST(PoseRecorderTest, MissedPosesAreInterpolatedSoThatTheBvhKeepsTheStreamsRate) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  PoseRecorder recorder(skeleton);
  EXPECT_EQ(recorder.ToMotion("a", 40.0).fps, 40.0);  // no frames: the default
  int64_t t = 1'000'000'000;
  for (int i = 0; i < 9; ++i) {
    ASSERT_TRUE(recorder.Add(MakePose(skeleton, t, i)));
    t += (i == 4) ? 200'000'000 : 20'000'000;  // 9 poses missed after the fifth
  }
  EXPECT_EQ(recorder.poses(), 9);
  EXPECT_EQ(recorder.filled(), 9);
  const Motion motion = recorder.ToMotion("a", 40.0);
  EXPECT_EQ(motion.num_frames(), 18);
  EXPECT_NEAR(motion.fps, 50.0, 1e-9);
}

TEST(PoseRecorderTest, BvhOfTheRecordingReadsBackWithTheSamePoses) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  PoseRecorder recorder(skeleton);
  std::vector<Pose> poses;
  for (int i = 0; i < 5; ++i) {
    poses.push_back(MakePose(skeleton, 1'000'000'000 + i * 25'000'000LL, 0.3 * i));
    ASSERT_TRUE(recorder.Add(poses.back()));
  }
  const Motion motion = recorder.ToMotion("alice");
  EXPECT_EQ(motion.num_frames(), 5);
  EXPECT_NEAR(motion.fps, 40.0, 1e-9);
  auto read = ParseBvh(WriteBvh(motion), "recorded.bvh");
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_EQ(read->num_frames(), 5);
  // BVH re-expresses joint frames, so compare what a renderer sees: global joint positions.
  GlobalPose a(skeleton), b(read->skeleton);
  for (int f = 0; f < 5; ++f) {
    ASSERT_TRUE(ForwardKinematics(skeleton, std::span<const double>(poses[f].dof_values), &a));
    ASSERT_TRUE(ForwardKinematics(read->skeleton, read->frame(f), &b));
    for (int j = 0; j < skeleton.num_joints(); ++j) {
      const auto jb = read->skeleton.FindJoint(skeleton.joint_name(j));
      ASSERT_TRUE(jb.has_value()) << skeleton.joint_name(j);
      EXPECT_LT((a.joints[j].translation_m - b.joints[*jb].translation_m).norm(), 1e-4)
          << "frame " << f << " joint " << skeleton.joint_name(j);
    }
  }
}

TEST(StickFigureTest, RejectsBadOptionsAndMismatchedPose) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  GlobalPose global(skeleton);
  StickFigureOptions tiny;
  tiny.width = 4;
  EXPECT_THAT(RenderStickFigurePng(skeleton, global, "/tmp/x.png", tiny).message(),
              HasSubstr("/tmp/x.png: image size must be 16..8192 px"));
  GlobalPose wrong;
  EXPECT_THAT(RenderStickFigurePng(skeleton, wrong, "/tmp/x.png").message(),
              HasSubstr("pose was not computed for this skeleton"));
  EXPECT_THAT(RenderStickFigurePng(skeleton, global, "/nonexistent-dir/figure.png").message(),
              HasSubstr("/nonexistent-dir/figure.png: cannot write PNG"));
}

TEST(StickFigureTest, FigureFitsTheImageUprightAndIsDrawn) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  GlobalPose global(skeleton);
  ASSERT_TRUE(ForwardKinematics(skeleton, std::span<const double>(skeleton.RestPose()), &global));
  StickFigureOptions options;
  options.width = 200;
  options.height = 300;
  const auto px = ProjectStickFigure(skeleton, global, options);
  ASSERT_EQ(static_cast<int>(px.size()), skeleton.num_joints() + skeleton.num_end_sites());
  for (const auto& p : px) {
    EXPECT_GE(p.x(), 200 * 0.08 - 1e-9);
    EXPECT_LE(p.x(), 200 * 0.92 + 1e-9);
    EXPECT_GE(p.y(), 300 * 0.08 - 1e-9);
    EXPECT_LE(p.y(), 300 * 0.92 + 1e-9);
  }
  // Y up in the world is up in the image: the head is above the feet.
  const int head = *skeleton.FindJoint("head");
  const int foot = *skeleton.FindJoint("lfoot");
  EXPECT_LT(px[head].y(), px[foot].y());

  const std::string path =
      (std::filesystem::temp_directory_path() / ("stick_" + std::to_string(getpid()) + ".png"))
          .string();
  ASSERT_TRUE(RenderStickFigurePng(skeleton, global, path, options).ok());
  cairo_surface_t* image = cairo_image_surface_create_from_png(path.c_str());
  ASSERT_EQ(cairo_surface_status(image), CAIRO_STATUS_SUCCESS);
  EXPECT_EQ(cairo_image_surface_get_width(image), 200);
  EXPECT_EQ(cairo_image_surface_get_height(image), 300);
  // The head joint's pixel is painted (not the white background).
  cairo_surface_flush(image);
  const unsigned char* data = cairo_image_surface_get_data(image);
  const int stride = cairo_image_surface_get_stride(image);
  const uint32_t pixel = *reinterpret_cast<const uint32_t*>(
      data + static_cast<int>(px[head].y()) * stride + static_cast<int>(px[head].x()) * 4);
  EXPECT_NE(pixel & 0xFFFFFFu, 0xFFFFFFu);
  const uint32_t corner = *reinterpret_cast<const uint32_t*>(data + 2 * stride + (200 - 3) * 4);
  EXPECT_EQ(corner & 0xFFFFFFu, 0xFFFFFFu);
  cairo_surface_destroy(image);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace posecast::client
