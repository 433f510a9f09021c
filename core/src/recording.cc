#include "posecast/core/recording.h"

#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"

namespace posecast {
namespace {

constexpr uint8_t kChunkRecord = 1;
constexpr uint8_t kFrameRecord = 2;
constexpr uint8_t kEndRecord = 'E';
constexpr size_t kRecordHeadBytes = 1 + 4 + 8;  // type, payload_len, t_ns
constexpr size_t kFileHeadBytes = kRecordingMagicSize + 2 + 2 + 8 + 4;
constexpr size_t kFlushBytes = 64 * 1024;

uint32_t Crc(std::string_view bytes) { return Crc32(bytes); }
uint32_t Crc(const uint8_t* data, size_t n) {
  return Crc32(std::string_view(reinterpret_cast<const char*>(data), n));
}

void PutU16(std::string* out, uint16_t v) {
  out->push_back(static_cast<char>(v & 0xff));
  out->push_back(static_cast<char>(v >> 8));
}
void PutU32(std::string* out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutU64(std::string* out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutU64At(uint8_t* out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out[i] = (v >> (8 * i)) & 0xff;
}
void PutF64At(uint8_t* out, double v) { PutU64At(out, std::bit_cast<uint64_t>(v)); }

uint16_t GetU16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t GetU32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
uint64_t GetU64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
double GetF64(const uint8_t* p) { return std::bit_cast<double>(GetU64(p)); }

bool ValidKey(std::string_view key) {
  if (key.empty()) return false;
  for (char c : key) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.' || c == '-')) {
      return false;
    }
  }
  return true;
}
bool ValidValue(std::string_view value) {
  for (char c : value) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) return false;
  }
  return true;
}

std::string KindName(uint16_t kind) {
  switch (kind) {
    case static_cast<uint16_t>(RecordingKind::kRawBytes):
      return "raw bytes";
    case static_cast<uint16_t>(RecordingKind::kFrames):
      return "frames";
  }
  return StrCat("unknown kind ", kind);
}

std::string Hex32(uint32_t v) { return StrCat("0x", absl::Hex(v, absl::kZeroPad8)); }

}  // namespace

void EncodeRecordedFrame(const TrackedFrame& frame, uint8_t out[kRecordedFrameBytes]) {
  PutU64At(out, static_cast<uint64_t>(frame.t_capture_ns));
  uint8_t* p = out + 8;
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& r = frame.sites[s];
    for (int i = 0; i < 3; ++i) PutF64At(p + 8 * i, r.position_m[i]);
    PutF64At(p + 24, r.orientation.w());
    PutF64At(p + 32, r.orientation.x());
    PutF64At(p + 40, r.orientation.y());
    PutF64At(p + 48, r.orientation.z());
    p[56] = (r.position_valid ? 1 : 0) | (r.orientation_valid ? 2 : 0);
    p[57] = static_cast<uint8_t>(frame.status[s]);
    p += 58;
  }
}

absl::StatusOr<std::string> EncodeRecordingHeader(const RecordingHeader& header) {
  if (header.kind != RecordingKind::kRawBytes && header.kind != RecordingKind::kFrames) {
    return absl::InvalidArgumentError(
        StrCat("unknown recording kind ", static_cast<int>(header.kind)));
  }
  std::string meta;
  for (const auto& [key, value] : header.metadata) {
    if (!ValidKey(key)) {
      return absl::InvalidArgumentError(
          StrCat("recording metadata key '", key, "' must match [a-z0-9_.-]+"));
    }
    if (!ValidValue(value)) {
      return absl::InvalidArgumentError(
          StrCat("recording metadata value of '", key, "' has control characters"));
    }
    StrAppend(&meta, key, "=", value, "\n");
  }
  if (meta.size() > kMaxRecordingMetadataBytes) {
    return absl::InvalidArgumentError(StrCat("recording metadata is ", meta.size(),
                                             " bytes, at most ", kMaxRecordingMetadataBytes));
  }
  std::string head(kRecordingMagic, kRecordingMagicSize);
  PutU16(&head, kRecordingVersion);
  PutU16(&head, static_cast<uint16_t>(header.kind));
  PutU64(&head, static_cast<uint64_t>(header.start_unix_ns));
  PutU32(&head, static_cast<uint32_t>(meta.size()));
  head += meta;
  PutU32(&head, Crc(head));
  return head;
}

namespace {

void AppendRecord(uint8_t type, int64_t t_ns, std::span<const uint8_t> payload, std::string* out) {
  const size_t start = out->size();
  out->push_back(static_cast<char>(type));
  PutU32(out, static_cast<uint32_t>(payload.size()));
  PutU64(out, static_cast<uint64_t>(t_ns));
  out->append(reinterpret_cast<const char*>(payload.data()), payload.size());
  PutU32(out, Crc(std::string_view(*out).substr(start)));
}

}  // namespace

void AppendFrameRecord(int64_t t_ns, const TrackedFrame& frame, std::string* out) {
  uint8_t payload[kRecordedFrameBytes];
  EncodeRecordedFrame(frame, payload);
  AppendRecord(kFrameRecord, t_ns, payload, out);
}

void AppendEndRecord(int64_t t_ns, uint64_t records, std::string* out) {
  uint8_t count[8];
  PutU64At(count, records);
  AppendRecord(kEndRecord, t_ns, count, out);
}

absl::StatusOr<std::unique_ptr<RecordingWriter>> RecordingWriter::Create(
    const std::string& path, const RecordingHeader& header) {
  absl::StatusOr<std::string> head = EncodeRecordingHeader(header);
  if (!head.ok()) {
    return absl::InvalidArgumentError(StrCat(path, ": ", head.status().message()));
  }
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (file == nullptr) {
    return absl::UnavailableError(
        StrCat(path, ": cannot create recording: ", std::strerror(errno)));
  }
  std::setvbuf(file, nullptr, _IOFBF, kFlushBytes);  // before any I/O on the stream
  if (std::fwrite(head->data(), 1, head->size(), file) != head->size()) {
    std::fclose(file);
    return absl::UnavailableError(StrCat(path, ": cannot write recording header"));
  }
  auto writer = std::unique_ptr<RecordingWriter>(new RecordingWriter(path, file, header.kind));
  writer->scratch_.reserve(kRecordHeadBytes + kMaxRecordingChunkBytes + 4);
  return writer;
}

RecordingWriter::~RecordingWriter() { Close().IgnoreError(); }

uint64_t RecordingWriter::records() const {
  std::lock_guard<std::mutex> lock(mu_);
  return records_;
}

absl::Status RecordingWriter::WriteRecordLocked(uint8_t type, int64_t t_ns,
                                                std::span<const uint8_t> payload) {
  if (!error_.ok()) return error_;
  if (file_ == nullptr) return absl::FailedPreconditionError(StrCat(path_, ": recording closed"));
  if (t_ns < last_t_ns_) t_ns = last_t_ns_;  // the format promises non-decreasing times
  last_t_ns_ = t_ns;
  scratch_.clear();
  AppendRecord(type, t_ns, payload, &scratch_);
  if (std::fwrite(scratch_.data(), 1, scratch_.size(), file_) != scratch_.size()) {
    error_ = absl::UnavailableError(StrCat(path_, ": write failed: ", std::strerror(errno)));
    return error_;
  }
  if (type != kEndRecord) ++records_;
  return absl::OkStatus();
}

absl::Status RecordingWriter::AppendChunk(int64_t t_ns, std::span<const uint8_t> bytes) {
  std::lock_guard<std::mutex> lock(mu_);
  if (kind_ != RecordingKind::kRawBytes) {
    return absl::FailedPreconditionError(StrCat(path_, ": a frame recording takes no raw bytes"));
  }
  while (!bytes.empty()) {
    const size_t n = std::min<size_t>(bytes.size(), kMaxRecordingChunkBytes);
    if (absl::Status s = WriteRecordLocked(kChunkRecord, t_ns, bytes.first(n)); !s.ok()) return s;
    bytes = bytes.subspan(n);
  }
  return absl::OkStatus();
}

absl::Status RecordingWriter::AppendFrame(int64_t t_ns, const TrackedFrame& frame) {
  std::lock_guard<std::mutex> lock(mu_);
  if (kind_ != RecordingKind::kFrames) {
    return absl::FailedPreconditionError(StrCat(path_, ": a raw recording takes no frames"));
  }
  uint8_t payload[kRecordedFrameBytes];
  EncodeRecordedFrame(frame, payload);
  return WriteRecordLocked(kFrameRecord, t_ns, payload);
}

absl::Status RecordingWriter::Close() {
  std::lock_guard<std::mutex> lock(mu_);
  if (file_ == nullptr) return error_;
  uint8_t count[8];
  PutU64At(count, records_);
  absl::Status status = WriteRecordLocked(kEndRecord, last_t_ns_, count);
  if (std::fclose(file_) != 0 && status.ok()) {
    status = absl::UnavailableError(StrCat(path_, ": close failed: ", std::strerror(errno)));
  }
  file_ = nullptr;
  if (!status.ok()) error_ = status;
  return status;
}

namespace {

// How far a recording read: the header, then every record up to `good_end`.
struct ReadProgress {
  bool header_read = false;
  size_t good_end = 0;  // the end of the last record that read
  uint64_t records = 0;
  int64_t last_t_ns = 0;
  bool ended = false;  // the end record read
};

absl::Status Walk(std::string_view text, std::string_view source, Recording* out,
                  ReadProgress* progress) {
  Recording& rec = *out;
  const auto* data = reinterpret_cast<const uint8_t*>(text.data());
  const size_t size = text.size();
  auto fail = [&](size_t offset, const std::string& what) {
    return absl::InvalidArgumentError(StrCat(source, ": offset ", offset, ": ", what));
  };
  if (size < kRecordingMagicSize || std::memcmp(data, kRecordingMagic, kRecordingMagicSize) != 0) {
    return fail(0, "not a posecast-agent recording (bad magic; expected \"PCREC\\r\\n\\x1a\")");
  }
  if (size < kFileHeadBytes) {
    return fail(
        size, StrCat("truncated header: ", size, " bytes, expected at least ", kFileHeadBytes + 4));
  }
  rec.version = GetU16(data + 8);
  if (rec.version != kRecordingVersion) {
    return fail(8, StrCat("unsupported recording version ", rec.version, " (this reader knows ",
                          kRecordingVersion, ")"));
  }
  const uint16_t kind = GetU16(data + 10);
  if (kind != static_cast<uint16_t>(RecordingKind::kRawBytes) &&
      kind != static_cast<uint16_t>(RecordingKind::kFrames)) {
    return fail(10, StrCat("unknown recording kind ", kind, " (1 raw bytes, 2 frames)"));
  }
  rec.header.kind = static_cast<RecordingKind>(kind);
  rec.header.start_unix_ns = static_cast<int64_t>(GetU64(data + 12));
  const uint32_t meta_len = GetU32(data + 20);
  if (meta_len > kMaxRecordingMetadataBytes) {
    return fail(20, StrCat("metadata length ", meta_len, " exceeds ", kMaxRecordingMetadataBytes));
  }
  const size_t header_end = kFileHeadBytes + meta_len;
  if (size < header_end + 4) {
    return fail(size, StrCat("truncated header: metadata of ", meta_len, " bytes and its checksum",
                             " need ", header_end + 4, " bytes, file has ", size));
  }
  const uint32_t header_crc = GetU32(data + header_end);
  if (Crc(data, header_end) != header_crc) {
    return fail(header_end, StrCat("header checksum mismatch (stored ", Hex32(header_crc),
                                   ", computed ", Hex32(Crc(data, header_end)), ")"));
  }
  std::string_view meta(text.data() + kFileHeadBytes, meta_len);
  size_t line_start = 0;
  while (line_start < meta.size()) {
    const size_t nl = meta.find('\n', line_start);
    if (nl == std::string_view::npos) {
      return fail(kFileHeadBytes + line_start, "metadata line without a line feed");
    }
    std::string_view line = meta.substr(line_start, nl - line_start);
    const size_t eq = line.find('=');
    if (eq == std::string_view::npos || !ValidKey(line.substr(0, eq)) ||
        !ValidValue(line.substr(eq + 1))) {
      return fail(kFileHeadBytes + line_start, "metadata line is not key=value");
    }
    rec.header.metadata[std::string(line.substr(0, eq))] = std::string(line.substr(eq + 1));
    line_start = nl + 1;
  }

  size_t offset = header_end + 4;
  progress->header_read = true;
  progress->good_end = offset;
  uint64_t index = 0;  // records read so far (the next record's number is index + 1)
  int64_t last_t_ns = 0;
  while (true) {
    if (offset == size) {
      return fail(offset, StrCat("truncated: ", index,
                                 " records and no end record (was the recording agent killed?)"));
    }
    const std::string where = StrCat("record ", index + 1, ": ");
    if (size - offset < kRecordHeadBytes + 4) {
      return fail(offset, StrCat(where, "truncated: ", size - offset, " bytes left, a record needs",
                                 " at least ", kRecordHeadBytes + 4));
    }
    const uint8_t type = data[offset];
    const uint32_t len = GetU32(data + offset + 1);
    const int64_t t_ns = static_cast<int64_t>(GetU64(data + offset + 5));
    if (type != kChunkRecord && type != kFrameRecord && type != kEndRecord) {
      return fail(offset, StrCat(where, "unknown record type ", static_cast<int>(type),
                                 " (expected 1 chunk, 2 frame or 'E' end)"));
    }
    if (len > kMaxRecordingChunkBytes) {
      return fail(offset + 1,
                  StrCat(where, "payload length ", len, " exceeds ", kMaxRecordingChunkBytes));
    }
    if (size - offset - kRecordHeadBytes - 4 < len) {
      return fail(offset, StrCat(where, "truncated: payload of ", len, " bytes and checksum need ",
                                 kRecordHeadBytes + len + 4, " bytes, ", size - offset, " left"));
    }
    const uint32_t stored = GetU32(data + offset + kRecordHeadBytes + len);
    const uint32_t computed = Crc(data + offset, kRecordHeadBytes + len);
    if (stored != computed) {
      return fail(offset, StrCat(where, "checksum mismatch (stored ", Hex32(stored), ", computed ",
                                 Hex32(computed), ")"));
    }
    if (t_ns < last_t_ns) {
      return fail(offset + 5,
                  StrCat(where, "time ", t_ns, " ns goes back (previous ", last_t_ns, " ns)"));
    }
    last_t_ns = t_ns;
    const uint8_t* payload = data + offset + kRecordHeadBytes;
    const size_t next = offset + kRecordHeadBytes + len + 4;
    if (type == kEndRecord) {
      if (len != 8)
        return fail(offset, StrCat(where, "end record payload is ", len, " bytes, not 8"));
      const uint64_t count = GetU64(payload);
      if (count != index) {
        return fail(offset,
                    StrCat(where, "end record counts ", count, " records, file has ", index));
      }
      progress->ended = true;
      progress->good_end = next;
      if (next != size) {
        return fail(next, StrCat(size - next, " bytes after the end record"));
      }
      return absl::OkStatus();
    }
    if (type == kChunkRecord) {
      if (rec.header.kind != RecordingKind::kRawBytes) {
        return fail(offset, StrCat(where, "a chunk record in a ", KindName(kind), " recording"));
      }
      if (len == 0) return fail(offset, StrCat(where, "empty chunk"));
      rec.chunks.push_back(RecordedChunk{t_ns, rec.bytes.size(), len});
      rec.bytes.append(reinterpret_cast<const char*>(payload), len);
    } else {
      if (rec.header.kind != RecordingKind::kFrames) {
        return fail(offset, StrCat(where, "a frame record in a ", KindName(kind), " recording"));
      }
      if (len != kRecordedFrameBytes) {
        return fail(offset, StrCat(where, "frame payload is ", len, " bytes, expected ",
                                   kRecordedFrameBytes));
      }
      RecordedFrame f;
      f.t_ns = t_ns;
      f.frame.t_capture_ns = static_cast<int64_t>(GetU64(payload));
      const uint8_t* p = payload + 8;
      for (int s = 0; s < kNumSensorSites; ++s) {
        SiteReading& r = f.frame.sites[s];
        r.position_m = Eigen::Vector3d(GetF64(p), GetF64(p + 8), GetF64(p + 16));
        r.orientation =
            Eigen::Quaterniond(GetF64(p + 24), GetF64(p + 32), GetF64(p + 40), GetF64(p + 48));
        const uint8_t flags = p[56];
        if (flags & ~3u) {
          return fail(
              offset + kRecordHeadBytes + 8 + 58 * s + 56,
              StrCat(where, "site ", s, ": unknown validity bits ", static_cast<int>(flags)));
        }
        r.position_valid = (flags & 1) != 0;
        r.orientation_valid = (flags & 2) != 0;
        if (p[57] > kMaxTrackerStatus) {
          return fail(offset + kRecordHeadBytes + 8 + 58 * s + 57,
                      StrCat(where, "site ", s, ": tracker status ", static_cast<int>(p[57]),
                             " out of range 0-", kMaxTrackerStatus));
        }
        f.frame.status[s] = static_cast<TrackerStatus>(p[57]);
        p += 58;
      }
      rec.frames.push_back(f);
    }
    ++index;
    offset = next;
    progress->good_end = next;
    progress->records = index;
    progress->last_t_ns = t_ns;
  }
}

}  // namespace

absl::StatusOr<Recording> ParseRecording(std::string_view text, std::string_view source) {
  Recording rec;
  ReadProgress progress;
  if (absl::Status s = Walk(text, source, &rec, &progress); !s.ok()) return s;
  return rec;
}

absl::StatusOr<Recording> ReadRecording(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  return ParseRecording(*bytes, path);
}

absl::StatusOr<RecordingRepair> RepairRecordingBytes(std::string_view bytes,
                                                     std::string_view source,
                                                     std::string* repaired) {
  Recording rec;
  ReadProgress progress;
  const absl::Status read = Walk(bytes, source, &rec, &progress);
  RecordingRepair repair;
  repair.records = progress.records;
  if (read.ok()) {
    repair.was_complete = true;
    repaired->assign(bytes);
    return repair;
  }
  if (!progress.header_read) {
    return absl::InvalidArgumentError(
        StrCat(read.message(), "; a recording whose header does not read cannot be repaired"));
  }
  repair.problem = std::string(read.message());
  repair.bytes_cut = bytes.size() - progress.good_end;
  repaired->assign(bytes.substr(0, progress.good_end));
  if (!progress.ended) AppendEndRecord(progress.last_t_ns, progress.records, repaired);
  return repair;
}

absl::StatusOr<RecordingRepair> RepairRecording(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  std::string repaired;
  absl::StatusOr<RecordingRepair> repair = RepairRecordingBytes(*bytes, path, &repaired);
  if (!repair.ok() || repair->was_complete) return repair;
  if (absl::Status s = WriteFileBytes(path, repaired, WriteDurability::kSynced); !s.ok()) return s;
  return repair;
}

}  // namespace posecast
