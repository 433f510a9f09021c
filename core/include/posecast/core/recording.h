// The .pcrec recording format: written by the agent (--record FILE) and by the server's takes
// (sensors.pcrec), read back by `posecast-agent replay` and `posecast-db solve`.
// Two kinds: the raw bytes a byte-stream tracker (IS-900 over serial/TCP) delivered, one record
// per read() with its arrival time, so a replay reproduces the chunk boundaries and timing the
// decoder saw; or decoded frames (every other source). Version 1, little-endian, every part
// checksummed (CRC-32, the zlib/PNG polynomial); docs/agent.md has the byte layout:
//
//   header  "PCREC\r\n\x1a" · u16 version · u16 kind · i64 start_unix_ns · u32 meta_len ·
//           meta (meta_len bytes of "key=value\n" lines) · u32 crc(header)
//   record  u8 type · u32 payload_len · i64 t_ns · payload · u32 crc(type … payload)
//           type 1 chunk (raw bytes, 1 … 1 MiB) | 2 frame (356 bytes) | 'E' end (u64 count)
//
// t_ns is nanoseconds since start_unix_ns (arrival time of a chunk, read time of a frame) and
// never decreases. A file without the end record is truncated (the recording agent was killed).
// The reader rejects anything else with the file, byte offset, record number and what was
// expected. Part of core, beside the .pcdb database format (fuzzed:
// tests/fuzz/agent_recording_fuzzer.cc).
#ifndef POSECAST_CORE_RECORDING_H_
#define POSECAST_CORE_RECORDING_H_

#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/tracked_frame.h"

namespace posecast {

inline constexpr uint16_t kRecordingVersion = 1;
inline constexpr char kRecordingMagic[] = "PCREC\r\n\x1a";  // 8 bytes without the NUL
inline constexpr size_t kRecordingMagicSize = 8;
inline constexpr uint32_t kMaxRecordingMetadataBytes = 64 * 1024;
inline constexpr uint32_t kMaxRecordingChunkBytes = 1024 * 1024;
inline constexpr uint32_t kRecordedFrameBytes = 8 + kNumSensorSites * (7 * 8 + 2);  // 356

enum class RecordingKind : uint16_t {
  kRawBytes = 1,  // chunk records only
  kFrames = 2,    // frame records only
};

struct RecordingHeader {
  RecordingKind kind = RecordingKind::kFrames;
  int64_t start_unix_ns = 0;
  // What produced the recording and how to decode it, e.g. source=is900, output_list=2,11,21,40,1.
  // Keys: [a-z0-9_.-]+, values: printable, no line breaks.
  std::map<std::string, std::string> metadata;
};

struct RecordedChunk {
  int64_t t_ns = 0;   // arrival time, since start_unix_ns
  size_t offset = 0;  // into Recording::bytes
  size_t size = 0;
};

struct RecordedFrame {
  int64_t t_ns = 0;  // read time, since start_unix_ns
  TrackedFrame frame;
};

struct Recording {
  int version = kRecordingVersion;
  RecordingHeader header;
  std::string bytes;  // every chunk's bytes, concatenated
  std::vector<RecordedChunk> chunks;
  std::vector<RecordedFrame> frames;

  std::string_view chunk_bytes(const RecordedChunk& c) const {
    return std::string_view(bytes).substr(c.offset, c.size);
  }
};

// Appends records to a file as they come (buffered; flushed at most every 64 KiB and on Close).
// Thread-safe. Errors name the path.
class RecordingWriter {
 public:
  // Fails on a header with bad metadata keys/values or a file that cannot be created.
  static absl::StatusOr<std::unique_ptr<RecordingWriter>> Create(const std::string& path,
                                                                 const RecordingHeader& header);
  ~RecordingWriter();  // Close(), ignoring its error
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  // Raw recordings only; 1 … kMaxRecordingChunkBytes bytes (longer reads are split).
  absl::Status AppendChunk(int64_t t_ns, std::span<const uint8_t> bytes);
  // Frame recordings only.
  absl::Status AppendFrame(int64_t t_ns, const TrackedFrame& frame);
  // Writes the end record and closes; later appends fail. Idempotent.
  absl::Status Close();

  RecordingKind kind() const { return kind_; }
  uint64_t records() const;
  const std::string& path() const { return path_; }

 private:
  RecordingWriter(std::string path, std::FILE* file, RecordingKind kind)
      : path_(std::move(path)), file_(file), kind_(kind) {}
  absl::Status WriteRecordLocked(uint8_t type, int64_t t_ns, std::span<const uint8_t> payload);

  std::string path_;
  std::FILE* file_;
  RecordingKind kind_;
  mutable std::mutex mu_;
  uint64_t records_ = 0;
  int64_t last_t_ns_ = 0;
  absl::Status error_;
  std::string scratch_;
};

// Parses a whole recording. `source` names it in errors (a path, or "<memory>").
absl::StatusOr<Recording> ParseRecording(std::string_view bytes, std::string_view source);
absl::StatusOr<Recording> ReadRecording(const std::string& path);

// The 356-byte frame payload (exposed for tests and tools).
void EncodeRecordedFrame(const TrackedFrame& frame, uint8_t out[kRecordedFrameBytes]);

// The bytes of a recording, for writers that do their own I/O (the server's takes write each
// batch with one write(2) and cut a failed one back). RecordingWriter is made of these.
// Fails on bad metadata keys/values or kind (messages without a path: prefix your own).
absl::StatusOr<std::string> EncodeRecordingHeader(const RecordingHeader& header);
// Appends one record; `t_ns` must not be less than the previous record's.
void AppendFrameRecord(int64_t t_ns, const TrackedFrame& frame, std::string* out);
void AppendEndRecord(int64_t t_ns, uint64_t records, std::string* out);

// What RepairRecording did.
struct RecordingRepair {
  bool was_complete = false;  // the file read as it was: nothing changed
  uint64_t records = 0;       // complete records in the repaired file
  uint64_t bytes_cut = 0;     // a torn last record, or everything from the first damaged one
  // Why the file did not read (ParseRecording's message): "… no end record …" when the writer
  // was only killed, a record's damage otherwise.
  std::string problem;
};
// Makes a recording whose writer was killed (power loss, SIGKILL, a crashed server) readable:
// keeps every record up to the first one that does not read (a torn or damaged record, and
// everything after it, is cut off) and writes the end record. A file whose header does not read
// cannot be repaired (the error names the file). Files that read are left untouched.
absl::StatusOr<RecordingRepair> RepairRecording(const std::string& path);
// The same on bytes in memory: `*repaired` gets the repaired file (the input when it read).
absl::StatusOr<RecordingRepair> RepairRecordingBytes(std::string_view bytes,
                                                     std::string_view source,
                                                     std::string* repaired);

}  // namespace posecast

#endif  // POSECAST_CORE_RECORDING_H_
