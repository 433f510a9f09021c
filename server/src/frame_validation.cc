#include "posecast/server/frame_validation.h"

#include <algorithm>
#include <cctype>

namespace posecast::server {

bool IsValidActorName(std::string_view name) {
  if (name.empty() || name.size() > kMaxActorNameLength) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
}

}  // namespace posecast::server
