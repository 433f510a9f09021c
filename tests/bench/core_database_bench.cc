// Database load time (DESIGN.md §5: a 1 M-pose database ready in ≤ 1 s) and checksum speed.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "posecast/core/database_format.h"
#include "posecast/core/motion_database.h"

namespace posecast {
namespace {

constexpr int kBenchFrames = 1'000'000;
constexpr int kFramesPerSequence = 10'000;

// A CMU-like 62-DOF skeleton: a 6-DOF root and 28 joints of 2 rotation DOFs each.
Skeleton Skeleton62() {
  RawSkeleton raw;
  raw.name = "bench62";
  RawJoint root;
  root.name = "root";
  root.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz},
               {DofType::kRz}, {DofType::kRy}, {DofType::kRx}};
  raw.joints.push_back(root);
  for (int j = 1; j <= 28; ++j) {
    RawJoint joint;
    joint.name = "joint" + std::to_string(j);
    joint.parent = (j - 1) / 2;  // a binary tree, parents first
    joint.offset_m = Eigen::Vector3d(0.01 * j, 0.1, -0.02 * (j % 3));
    joint.dofs = {{DofType::kRx}, {DofType::kRz}};
    raw.joints.push_back(joint);
  }
  absl::StatusOr<Skeleton> skeleton = BuildSkeleton(raw);
  if (!skeleton.ok() || skeleton->num_dofs() != 62) std::abort();
  return *std::move(skeleton);
}

// Built once per process, in /tmp.
const std::string& BenchDatabasePath() {
  static const std::string path = [] {
    const std::string p = "/tmp/posecast_bench_1m_" + std::to_string(::getpid()) + ".pcdb";
    MotionDatabaseBuilder builder;
    const Skeleton skeleton = Skeleton62();
    Motion motion;
    motion.skeleton = skeleton;
    motion.fps = 120.0;
    motion.poses.resize(static_cast<size_t>(kFramesPerSequence) * 62);
    for (int s = 0; s < kBenchFrames / kFramesPerSequence; ++s) {
      motion.name = "seq" + std::to_string(s);
      for (size_t i = 0; i < motion.poses.size(); ++i) {
        motion.poses[i] = 1e-4 * static_cast<double>((i * 7 + s * 13) % 20000) - 1.0;
      }
      if (!builder.Add(motion, "bench", "S" + std::to_string(s % 10)).ok()) std::abort();
    }
    if (!builder.WriteFile(p).ok()) std::abort();
    std::atexit([] { std::filesystem::remove(BenchDatabasePath()); });
    return p;
  }();
  return path;
}

void BM_OpenDatabase(benchmark::State& state) {
  const std::string& path = BenchDatabasePath();
  for (auto _ : state) {
    absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(path);
    if (!db.ok()) {
      state.SkipWithError(std::string(db.status().message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(db->frame(0)[0]);
    benchmark::DoNotOptimize(db->frame(db->num_frames() - 1)[61]);
  }
  state.counters["poses"] = kBenchFrames;
  state.SetBytesProcessed(state.iterations() *
                          static_cast<int64_t>(std::filesystem::file_size(path)));
}
BENCHMARK(BM_OpenDatabase)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Checksum(benchmark::State& state) {
  std::vector<unsigned char> bytes(static_cast<size_t>(state.range(0)));
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<unsigned char>(i * 131 + 7);
  for (auto _ : state) {
    benchmark::DoNotOptimize(pcdb::DatabaseChecksum(bytes));
  }
  state.SetBytesProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_Checksum)->Arg(4 << 10)->Arg(1 << 20)->Arg(64 << 20);

}  // namespace
}  // namespace posecast
