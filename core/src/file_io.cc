#include "posecast/core/file_io.h"

#include <zlib.h>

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

}  // namespace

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

absl::Status WriteFileBytes(const std::string& path, std::string_view bytes) {
  const std::string temp = path + ".tmp";
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) {
      return absl::PermissionDeniedError(StrCat(path, ": cannot create: ", std::strerror(errno)));
    }
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      std::remove(temp.c_str());
      return absl::DataLossError(StrCat(path, ": write failed"));
    }
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(temp.c_str());
    return absl::PermissionDeniedError(
        StrCat(path, ": cannot rename into place: ", std::strerror(err)));
  }
  return absl::OkStatus();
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
