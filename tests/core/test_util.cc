#include "core/test_util.h"

#include <zlib.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "absl/strings/str_split.h"

namespace posecast::testing {

std::optional<std::string> SharedDataDir() {
  const std::string dir = POSECAST_SHARED_DATA;
  if (std::filesystem::exists(std::filesystem::path(dir) / "MANIFEST.tsv")) return dir;
  return std::nullopt;
}

std::string TestDataDir() { return POSECAST_TEST_DATA; }

std::vector<ManifestRow> ReadManifest(const std::string& data_dir) {
  std::vector<ManifestRow> rows;
  std::ifstream in(std::filesystem::path(data_dir) / "MANIFEST.tsv");
  std::string line;
  std::vector<std::string> header;
  auto column = [&](const std::vector<std::string>& cells, const std::string& name) {
    for (size_t i = 0; i < header.size() && i < cells.size(); ++i) {
      if (header[i] == name) return cells[i];
    }
    return std::string();
  };
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::vector<std::string> cells = absl::StrSplit(line, '\t');
    if (header.empty()) {
      header = cells;
      continue;
    }
    ManifestRow row;
    row.path = column(cells, "path");
    row.format = column(cells, "format");
    row.subject = column(cells, "subject");
    row.behaviour = column(cells, "behaviour");
    const std::string fps = column(cells, "fps");
    const std::string frames = column(cells, "frames");
    row.fps = fps.empty() ? 0.0 : std::stod(fps);
    row.frames = frames.empty() ? -1 : std::stoll(frames);
    rows.push_back(row);
  }
  return rows;
}

std::string GzipBytes(std::string_view data) {
  z_stream s{};
  deflateInit2(&s, 9, Z_DEFLATED, 16 + MAX_WBITS, 8, Z_DEFAULT_STRATEGY);
  std::string out(deflateBound(&s, data.size()) + 32, '\0');
  s.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  s.avail_in = static_cast<uInt>(data.size());
  s.next_out = reinterpret_cast<Bytef*>(out.data());
  s.avail_out = static_cast<uInt>(out.size());
  deflate(&s, Z_FINISH);
  out.resize(s.total_out);
  deflateEnd(&s);
  return out;
}

Skeleton RandomSkeleton(uint32_t seed, int num_joints) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_int_distribution<int> order_pick(0, 5);
  std::uniform_int_distribution<int> dof_count(0, 3);
  RawSkeleton raw;
  raw.name = "random" + std::to_string(seed);
  for (int j = 0; j < num_joints; ++j) {
    RawJoint joint;
    joint.name = j == 0 ? "root" : "j" + std::to_string(j);
    joint.parent = j == 0 ? -1 : std::uniform_int_distribution<int>(0, j - 1)(rng);
    joint.offset_m = Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * 0.3;
    joint.pre_rotation =
        Eigen::Quaterniond(unit(rng), unit(rng), unit(rng), unit(rng)).normalized();
    joint.rotation_order = kAllEulerOrders[order_pick(rng)];
    if (j == 0) {
      joint.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz},
                    {DofType::kRz}, {DofType::kRy}, {DofType::kRx}};
    } else {
      std::vector<DofType> types = {DofType::kRx, DofType::kRy, DofType::kRz};
      std::shuffle(types.begin(), types.end(), rng);
      const int count = dof_count(rng);
      for (int k = 0; k < count; ++k) joint.dofs.push_back({types[k]});
    }
    raw.joints.push_back(joint);
  }
  for (int j = 0; j < num_joints; j += 3) {
    raw.end_sites.push_back(
        {"end" + std::to_string(j), j, Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * 0.2});
  }
  auto built = BuildSkeleton(raw);
  if (!built.ok()) {
    ADD_FAILURE() << built.status();
    std::abort();
  }
  return *std::move(built);
}

std::vector<double> RandomPose(const Skeleton& skeleton, uint32_t seed, double max_angle_rad) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<double> pose(skeleton.num_dofs());
  for (int d = 0; d < skeleton.num_dofs(); ++d) {
    pose[d] = IsRotation(skeleton.dofs()[d].type) ? unit(rng) * max_angle_rad : unit(rng);
  }
  return pose;
}

}  // namespace posecast::testing
