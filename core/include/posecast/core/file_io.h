// Reading whole files, transparently decompressing gzip (detected by its magic bytes), and
// helpers shared by the text parsers.
#ifndef POSECAST_CORE_FILE_IO_H_
#define POSECAST_CORE_FILE_IO_H_

#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace posecast {

// The file's bytes; gunzipped when it starts with the gzip magic. Errors name the path.
absl::StatusOr<std::string> ReadFileBytes(const std::string& path);

// Gunzips `bytes` (one or more concatenated gzip members). `source` names it in errors.
absl::StatusOr<std::string> Gunzip(std::string_view bytes, std::string_view source);

// CRC-32 (zlib's, the PNG/gzip polynomial) of `bytes`; `crc` continues an earlier value.
uint32_t Crc32(std::string_view bytes, uint32_t crc = 0);

enum class WriteDurability {
  kAtomic,  // readers see the old file or the new one (temporary file + rename)
  // ... and a power cut does too: the file is fsynced before the rename, its folder after it
  // (state that must survive the machine, e.g. the server's --state-dir).
  kSynced,
};

// Writes `bytes` to `path` (temporary file PATH.tmp + rename). Errors name the path.
absl::Status WriteFileBytes(const std::string& path, std::string_view bytes,
                            WriteDurability durability = WriteDurability::kAtomic);

// Removes `path` and fsyncs its folder; OK when there is no such file.
absl::Status RemoveFileSynced(const std::string& path);

// The file name without folders and without the extensions .gz and then the format extension:
// "a/b/02_01.amc.gz" → "02_01".
std::string StemOf(std::string_view path);

}  // namespace posecast

#endif  // POSECAST_CORE_FILE_IO_H_
