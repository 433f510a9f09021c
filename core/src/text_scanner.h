// Line-by-line scanning of text formats (ASF, AMC, BVH) with errors that name source and line.
// Accepts LF and CRLF; tokens are separated by spaces, tabs, and (optionally) given characters.
#ifndef POSECAST_CORE_SRC_TEXT_SCANNER_H_
#define POSECAST_CORE_SRC_TEXT_SCANNER_H_

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "posecast/core/str_cat.h"

namespace posecast::internal {

class TextScanner {
 public:
  TextScanner(std::string_view text, std::string_view source) : text_(text), source_(source) {}

  // Advances to the next line; false at end of text. The line excludes "\n" and a trailing "\r".
  bool NextLine();
  // Puts the current line back so the next NextLine() returns it again.
  void PushBack() { pushed_back_ = true; }
  std::string_view line() const { return line_; }
  int line_number() const { return line_number_; }
  bool at_end() const { return pos_ >= text_.size() && !pushed_back_; }
  std::string_view source() const { return source_; }

  // InvalidArgument "<source>:<line>: <message>" for the current line (or a given one).
  absl::Status Error(std::string_view message) const { return ErrorAt(line_number_, message); }
  absl::Status ErrorAt(int line, std::string_view message) const {
    return absl::InvalidArgumentError(StrCat(source_, ":", line, ": ", message));
  }

 private:
  std::string_view text_;
  std::string_view source_;
  size_t pos_ = 0;
  std::string_view line_;
  int line_number_ = 0;
  bool pushed_back_ = false;
};

// Splits on spaces, tabs, and any of `extra_separators`; never returns empty tokens.
std::vector<std::string_view> Tokenize(std::string_view line,
                                       std::string_view extra_separators = {});
// Line with leading/trailing blanks removed.
std::string_view Trim(std::string_view s);

// Parses a whole token as a finite double / integer; false on anything else (no partial parses,
// no "nan"/"inf").
bool ParseDouble(std::string_view token, double* value);
bool ParseInt(std::string_view token, long long* value);

// For messages: the token, shortened and quoted.
std::string Quote(std::string_view token);

}  // namespace posecast::internal

#endif  // POSECAST_CORE_SRC_TEXT_SCANNER_H_
