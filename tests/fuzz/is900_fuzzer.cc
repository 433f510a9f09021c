// The IS-900 decoder and reply parsers on arbitrary bytes. The first bytes choose the format,
// units, an output list and station set, and split points; the rest is the stream. Checks: no
// crash; every record belongs to a configured station and carries exactly its list's items;
// values flagged valid are finite (orientations unit); bytes are conserved (in = skipped +
// decoded record lengths + buffered); parsed status records re-format to the same fields.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <string_view>
#include <vector>

#include "posecast/is900/decoder.h"
#include "posecast/is900/protocol.h"
#include "posecast/is900/status_record.h"

namespace {

using namespace posecast::is900;

void Check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "invariant failed: %s\n", what);
    std::abort();
  }
}

constexpr int kCodes[] = {0, 1, 2, 4, 11, 21, 22, 40};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  // Reply parsers on the raw bytes.
  size_t end = 0;
  if (std::optional<StatusRecord> s = FindStatusRecord(text, &end)) {
    Check(end <= size && end >= size_t(kStatusRecordLengthLater), "status end");
    absl::StatusOr<StatusRecord> again =
        ParseStatusRecord(FormatStatusRecord(*s, s->length == kStatusRecordLengthLater));
    Check(again.ok() && again->flags == s->flags && again->bit_error == s->bit_error,
          "status record re-format");
  }
  if (size == size_t(kStatusRecordLength) || size == size_t(kStatusRecordLengthLater)) {
    (void)ParseStatusRecord(text);
  }
  if (FindStationStates(text, &end)) Check(end <= size, "station states end");
  (void)ParseOutputListCommand(text.substr(0, 64));

  if (size < 4) return 0;
  const Format format = (data[0] & 1) ? Format::kAscii : Format::kBinary;
  const Units units = (data[0] & 2) ? Units::kInches : Units::kCentimetres;
  std::vector<int> codes;
  for (int i = 0; i < 8; ++i) {
    if (data[1] & (1 << i)) codes.push_back(kCodes[i]);
  }
  if (data[0] & 4) codes.push_back(1);  // a second CR LF at the end
  if (codes.empty()) codes.push_back(2);
  absl::StatusOr<OutputList> list = OutputList::Create(codes);
  Check(list.ok(), "list of known items");
  std::vector<int> stations;
  for (int s = 1; s <= kMaxStations; ++s) {
    if (((data[2] | (data[0] & 0xF0) << 4) >> ((s - 1) % 12)) & 1) stations.push_back(s);
  }
  if (stations.empty()) stations.push_back(1);
  absl::StatusOr<DecoderConfig> config = DecoderConfig::ForStations(stations, *list, format, units);
  Check(config.ok(), "config");
  absl::StatusOr<Decoder> decoder = Decoder::Create(*config);
  Check(decoder.ok(), "decoder");
  const size_t length = size_t(list->RecordLength(format));
  const uint8_t split_seed = data[3];
  std::span<const uint8_t> stream(data + 4, size - 4);

  uint64_t decoded_bytes = 0;
  auto on_record = [&](const StationRecord& r) {
    Check(r.station >= 1 && r.station <= kMaxStations, "station range");
    Check(!config->lists[size_t(r.station - 1)].empty(), "configured station");
    Check(r.has_position == list->Contains(OutputItem::kPosition), "has_position");
    Check(r.has_quaternion == list->Contains(OutputItem::kQuaternion), "has_quaternion");
    Check(r.has_euler == list->Contains(OutputItem::kEuler), "has_euler");
    Check(r.has_timestamp == list->Contains(OutputItem::kTimestamp), "has_timestamp");
    Check(r.has_tracking_status == list->Contains(OutputItem::kTrackingStatus), "has_status");
    if (r.position_valid) Check(r.position_m.allFinite(), "finite valid position");
    if (r.orientation_valid) {
      Check(r.orientation.coeffs().allFinite(), "finite valid orientation");
      Check(std::abs(r.orientation.norm() - 1.0) < 1e-9, "unit valid orientation");
    }
    if (r.timestamp_valid) Check(std::isfinite(r.tracker_time_s), "finite valid timestamp");
    if (r.has_tracking_status) Check(r.tracking_status >= 0 && r.tracking_status <= 255, "status");
    decoded_bytes += length;
  };
  // Split the stream into reads of pseudo-random sizes derived from split_seed.
  uint32_t state = split_seed * 2654435761u + 1;
  size_t at = 0;
  while (at < stream.size()) {
    state = state * 1664525u + 1013904223u;
    const size_t n = std::min<size_t>(stream.size() - at, 1 + (state >> 24) % 97);
    decoder->Feed(stream.subspan(at, n), on_record);
    at += n;
  }
  const DecoderStats& st = decoder->stats();
  Check(st.bytes_in == stream.size(), "bytes_in");
  Check(st.bytes_in == st.bytes_skipped + decoded_bytes + decoder->buffered(), "bytes conserved");
  Check(decoder->buffered() < size_t(std::max(3, decoder->max_record_length())),
        "buffered less than a record");
  return 0;
}
