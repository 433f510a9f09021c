// Fuzzes the agent's recording reader (posecast::ParseRecording) and its repair. Each
// input is tried as is and with every checksum it contains recomputed, so that mutations reach
// the record and frame decoding instead of stopping at the first CRC mismatch. Invariant of the
// repair: whatever it accepts reads afterwards, with the records it says it kept. A raw recording
// that reads is also decoded as IS-900 bytes (is900::DecodeRecording, as posecast-db solve does):
// its metadata is checked, and the frames it gives never outnumber the records decoded.
#include <zlib.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "posecast/core/recording.h"
#include "posecast/is900/recording_decoder.h"

namespace {

uint32_t Crc(const std::string& s, size_t begin, size_t end) {
  return static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0),
                                     reinterpret_cast<const Bytef*>(s.data() + begin),
                                     static_cast<uInt>(end - begin)));
}

uint32_t U32(const std::string& s, size_t at) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<uint8_t>(s[at + i]);
  return v;
}

void PutU32(std::string* s, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) (*s)[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}

// Layout: recording.h. Stops at the first part that does not fit.
std::string Reseal(std::string s) {
  constexpr size_t kHead = 24;
  if (s.size() < kHead + 4) return s;
  const uint32_t meta = U32(s, 20);
  if (meta > s.size() || s.size() - kHead - 4 < meta) return s;
  size_t at = kHead + meta;
  PutU32(&s, at, Crc(s, 0, at));
  at += 4;
  while (s.size() - at >= 13 + 4) {
    const uint32_t len = U32(s, at + 1);
    if (len > s.size() || s.size() - at - 13 - 4 < len) break;
    PutU32(&s, at + 13 + len, Crc(s, at, at + 13 + len));
    at += 13 + len + 4;
  }
  return s;
}

void Exercise(const std::string& bytes) {
  absl::StatusOr<posecast::Recording> rec = posecast::ParseRecording(bytes, "<fuzz>");
  std::string repaired;
  absl::StatusOr<posecast::RecordingRepair> repair =
      posecast::RepairRecordingBytes(bytes, "<fuzz>", &repaired);
  if (repair.ok() != rec.ok() && rec.ok()) __builtin_trap();  // a readable file is repairable
  if (repair.ok()) {
    if (repair->was_complete != rec.ok()) __builtin_trap();
    if (repair->bytes_cut > bytes.size()) __builtin_trap();
    absl::StatusOr<posecast::Recording> again = posecast::ParseRecording(repaired, "<repaired>");
    if (!again.ok()) __builtin_trap();
    if (again->frames.size() + again->chunks.size() != repair->records) __builtin_trap();
  }
  if (!rec.ok()) {
    if (rec.status().message().empty()) __builtin_trap();
    return;
  }
  size_t total = 0;
  for (const posecast::RecordedChunk& c : rec->chunks) {
    if (c.offset != total || c.size == 0) __builtin_trap();
    total += rec->chunk_bytes(c).size();
  }
  if (total != rec->bytes.size()) __builtin_trap();
  if (!rec->chunks.empty() && !rec->frames.empty()) __builtin_trap();  // one kind per file
  if (rec->header.kind == posecast::RecordingKind::kRawBytes) {
    absl::StatusOr<posecast::is900::DecodedRecording> decoded =
        posecast::is900::DecodeRecording(*rec, "");
    if (!decoded.ok()) {
      if (decoded.status().message().empty()) __builtin_trap();
    } else {
      if (decoded->frames.size() > decoded->counters.at("records")) __builtin_trap();
      if (decoded->counters.at("chunks") != rec->chunks.size()) __builtin_trap();
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  Exercise(bytes);
  Exercise(Reseal(bytes));
  return 0;
}
