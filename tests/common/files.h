// Files for tests: a temporary folder removed afterwards, whole-file reads and writes.
#ifndef POSECAST_TESTS_COMMON_FILES_H_
#define POSECAST_TESTS_COMMON_FILES_H_

#include <string>
#include <string_view>

namespace posecast::testing {

// A fresh folder under the system's temporary directory (`<prefix>XXXXXX`), removed with
// everything in it on destruction. A folder that cannot be made ends the test binary with a
// message naming the pattern (nothing sensible can run without it).
class TempDir {
 public:
  explicit TempDir(std::string_view prefix = "posecast_test_");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  // `path()/name`.
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// The bytes of `path`; "" when it is missing or unreadable.
std::string ReadFile(const std::string& path);
// Replaces `path` with `text` (bytes as given).
void WriteFile(const std::string& path, const std::string& text);

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_COMMON_FILES_H_
