// String concatenation for messages. Debian's abseil is built with its own absl::string_view
// (ABSL_OPTION_USE_STD_STRING_VIEW 0), so absl::StrCat rejects std::string_view arguments; this
// StrCat accepts std::string_view, strings, characters arrays and numbers alike.
#ifndef POSECAST_CORE_STR_CAT_H_
#define POSECAST_CORE_STR_CAT_H_

#include <string>
#include <string_view>
#include <type_traits>

#include "absl/strings/str_cat.h"

namespace posecast {
namespace str_cat_internal {

template <typename T>
void AppendPiece(std::string* out, const T& value) {
  if constexpr (std::is_same_v<T, char>) {
    out->push_back(value);
  } else if constexpr (std::is_convertible_v<const T&, std::string_view>) {
    out->append(std::string_view(value));
  } else {
    absl::StrAppend(out, value);  // numbers, absl::string_view, absl::Hex, ...
  }
}

}  // namespace str_cat_internal

template <typename... Args>
void StrAppend(std::string* out, const Args&... args) {
  (str_cat_internal::AppendPiece(out, args), ...);
}

template <typename... Args>
std::string StrCat(const Args&... args) {
  std::string out;
  StrAppend(&out, args...);
  return out;
}

}  // namespace posecast

#endif  // POSECAST_CORE_STR_CAT_H_
