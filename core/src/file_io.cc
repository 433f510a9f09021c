#include "posecast/core/file_io.h"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "posecast/core/str_cat.h"

namespace posecast {
namespace {

bool IsGzip(std::string_view bytes) {
  return bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f &&
         static_cast<unsigned char>(bytes[1]) == 0x8b;
}

// Refuse absurd expansion (a decompression bomb or corrupt stream) rather than exhaust memory.
constexpr size_t kMaxDecompressedBytes = size_t{4} << 30;

// fsync of the folder holding `path`, so that a rename or unlink in it survives a power cut.
absl::Status SyncFolderOf(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const std::string folder =
      slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const int fd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) {
    return absl::InternalError(StrCat(folder, ": cannot open the folder: ", std::strerror(errno)));
  }
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) return absl::InternalError(StrCat(folder, ": fsync failed: ", std::strerror(err)));
  return absl::OkStatus();
}

}  // namespace

uint32_t Crc32(std::string_view bytes, uint32_t crc) {
  // zlib takes uInt lengths: feed it at most 1 GiB at a time.
  while (!bytes.empty()) {
    const size_t n = std::min<size_t>(bytes.size(), size_t{1} << 30);
    crc = static_cast<uint32_t>(
        crc32(crc, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(n)));
    bytes.remove_prefix(n);
  }
  return crc;
}

absl::StatusOr<std::string> Gunzip(std::string_view bytes, std::string_view source) {
  std::string out;
  z_stream stream;
  std::memset(&stream, 0, sizeof(stream));
  // 16 + MAX_WBITS: gzip wrapper only.
  if (inflateInit2(&stream, 16 + MAX_WBITS) != Z_OK) {
    return absl::InternalError(StrCat(source, ": cannot initialise zlib"));
  }
  stream.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  stream.avail_in = static_cast<uInt>(bytes.size());
  char buffer[1 << 16];
  int rc = Z_OK;
  while (true) {
    stream.next_out = reinterpret_cast<Bytef*>(buffer);
    stream.avail_out = sizeof(buffer);
    rc = inflate(&stream, Z_NO_FLUSH);
    if (rc != Z_OK && rc != Z_STREAM_END) break;
    out.append(buffer, sizeof(buffer) - stream.avail_out);
    if (out.size() > kMaxDecompressedBytes) {
      inflateEnd(&stream);
      return absl::InvalidArgumentError(
          StrCat(source, ": gzip data expands beyond ", kMaxDecompressedBytes, " bytes"));
    }
    if (rc == Z_STREAM_END) {
      // Concatenated members: continue with the next one if more input follows.
      if (stream.avail_in == 0) break;
      if (!IsGzip(
              std::string_view(reinterpret_cast<const char*>(stream.next_in), stream.avail_in))) {
        break;  // trailing garbage after a complete member is ignored, as gzip(1) does
      }
      inflateReset(&stream);
      continue;
    }
    if (stream.avail_in == 0 && stream.avail_out != 0) {
      rc = Z_BUF_ERROR;
      break;
    }
  }
  const uLong consumed = stream.total_in;
  inflateEnd(&stream);
  if (rc != Z_STREAM_END) {
    return absl::InvalidArgumentError(
        StrCat(source, ": corrupt or truncated gzip data (zlib error ", rc,
               rc == Z_BUF_ERROR ? ", input ends early" : "", ") near compressed byte ", consumed));
  }
  return out;
}

absl::StatusOr<std::string> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return absl::NotFoundError(StrCat(path, ": cannot open: ", std::strerror(errno)));
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return absl::DataLossError(StrCat(path, ": read error"));
  std::string bytes = std::move(buffer).str();
  if (IsGzip(bytes)) return Gunzip(bytes, path);
  return bytes;
}

absl::Status WriteFileBytes(const std::string& path, std::string_view bytes,
                            WriteDurability durability) {
  const bool sync = durability == WriteDurability::kSynced;
  const std::string temp = path + ".tmp";
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    return absl::PermissionDeniedError(StrCat(path, ": cannot create: ", std::strerror(errno)));
  }
  size_t done = 0;
  bool ok = true;
  while (ok && done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    ok = n > 0;
    if (ok) done += static_cast<size_t>(n);
  }
  ok = ok && (!sync || ::fsync(fd) == 0);
  ok = ::close(fd) == 0 && ok;
  if (!ok) {
    const int err = errno;
    std::remove(temp.c_str());
    return absl::DataLossError(StrCat(path, ": write failed: ", std::strerror(err)));
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(temp.c_str());
    return absl::PermissionDeniedError(
        StrCat(path, ": cannot rename into place: ", std::strerror(err)));
  }
  return sync ? SyncFolderOf(path) : absl::OkStatus();
}

absl::Status RemoveFileSynced(const std::string& path) {
  if (::unlink(path.c_str()) != 0) {
    if (errno == ENOENT) return absl::OkStatus();
    return absl::PermissionDeniedError(StrCat(path, ": cannot remove: ", std::strerror(errno)));
  }
  return SyncFolderOf(path);
}

std::string StemOf(std::string_view path) {
  const size_t slash = path.find_last_of('/');
  std::string_view name = slash == std::string_view::npos ? path : path.substr(slash + 1);
  if (name.size() > 3 && name.substr(name.size() - 3) == ".gz") name.remove_suffix(3);
  const size_t dot = name.find_last_of('.');
  if (dot != std::string_view::npos && dot > 0) name = name.substr(0, dot);
  return std::string(name);
}

}  // namespace posecast
