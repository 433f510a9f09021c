// The server's state directory (posecast-server --state-dir DIR, docs/service.md "State"):
// every calibration applied to an actor is kept as DIR/calibrations/ACTOR.json (the calibration
// file of posecast-db calibrate, plus the actor and the time), written durably and atomically
// (WriteFileBytes with WriteDurability::kSynced), so a restarted server gives every actor back
// the body it was calibrated to. No gRPC here.
#ifndef POSECAST_SERVER_CALIBRATION_STORE_H_
#define POSECAST_SERVER_CALIBRATION_STORE_H_

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/synth/calibration_file.h"

namespace posecast::server {

class CalibrationStore {
 public:
  // Creates DIR and DIR/calibrations when missing; fails naming the path when it cannot, or
  // when the folder is not writable (checked by writing and removing a probe file).
  static absl::StatusOr<CalibrationStore> Open(const std::string& state_dir);

  const std::string& directory() const { return directory_; }  // DIR/calibrations
  std::string PathFor(std::string_view actor) const;

  // Replaces the actor's file with `text` (durably). The actor name must be valid.
  absl::Status Save(std::string_view actor, std::string_view text) const;

  // Removes the actor's file (durably); OK when there is none.
  absl::Status Remove(std::string_view actor) const;

  struct Entry {
    std::string actor;  // the file's stem
    std::string path;
    std::string text;                            // the file as read
    absl::StatusOr<synth::CalibratedBody> body;  // the parsed file, or why it cannot be used
  };
  // Every DIR/calibrations/*.json, sorted by name; a file whose stem is not a valid actor name
  // comes back with an error. Other files (e.g. a temporary left by a crash) are ignored.
  std::vector<Entry> Load() const;

 private:
  explicit CalibrationStore(std::string directory) : directory_(std::move(directory)) {}
  // PathFor(actor), or INVALID_ARGUMENT when `actor` is not a valid actor name.
  absl::StatusOr<std::string> CheckedPath(std::string_view actor) const;
  std::string directory_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_CALIBRATION_STORE_H_
