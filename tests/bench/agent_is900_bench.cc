// Decode throughput of the IS-900 streaming decoder: six stations of the recommended list
// (2,11,21,40,1) in binary and ASCII, fed in reads of the given size. Reports bytes/s and
// records/s (counters).
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "posecast/is900/decoder.h"
#include "posecast/is900/encoder.h"

namespace posecast::is900 {
namespace {

std::vector<uint8_t> MakeStream(Format format, int cycles, double garbage_fraction) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<uint8_t> bytes;
  std::vector<uint8_t> record(256);
  for (int c = 0; c < cycles; ++c) {
    for (int st = 1; st <= 6; ++st) {
      StationSample s;
      s.station = st;
      s.position_m = Eigen::Vector3d(n(rng), n(rng), n(rng));
      s.orientation = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
      s.tracker_time_s = c / 60.0;
      const size_t len =
          EncodeRecord(s, OutputList::Recommended(), format, Units::kCentimetres, record);
      bytes.insert(bytes.end(), record.begin(), record.begin() + len);
      if (std::uniform_real_distribution<double>(0, 1)(rng) < garbage_fraction) {
        for (int k = 0; k < 20; ++k) bytes.push_back(uint8_t(rng()));
      }
    }
  }
  return bytes;
}

void BM_Decode(benchmark::State& state, Format format, double garbage_fraction) {
  const size_t read_size = size_t(state.range(0));
  const std::vector<uint8_t> bytes = MakeStream(format, 1000, garbage_fraction);
  const std::vector<int> stations = {1, 2, 3, 4, 5, 6};
  absl::StatusOr<DecoderConfig> config =
      DecoderConfig::ForStations(stations, OutputList::Recommended(), format, Units::kCentimetres);
  absl::StatusOr<Decoder> decoder = Decoder::Create(*config);
  uint64_t records = 0;
  for (auto _ : state) {
    for (size_t i = 0; i < bytes.size(); i += read_size) {
      const size_t n = std::min(read_size, bytes.size() - i);
      decoder->Feed(std::span<const uint8_t>(bytes.data() + i, n),
                    [&](const StationRecord& r) { records += r.station; });
    }
  }
  benchmark::DoNotOptimize(records);
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(bytes.size()));
  state.counters["records/s"] =
      benchmark::Counter(double(decoder->stats().records), benchmark::Counter::kIsRate);
}

BENCHMARK_CAPTURE(BM_Decode, binary, Format::kBinary, 0.0)->Arg(1)->Arg(64)->Arg(4096);
BENCHMARK_CAPTURE(BM_Decode, ascii, Format::kAscii, 0.0)->Arg(1)->Arg(64)->Arg(4096);
BENCHMARK_CAPTURE(BM_Decode, binary_garbage5pct, Format::kBinary, 0.05)->Arg(64);

}  // namespace
}  // namespace posecast::is900
