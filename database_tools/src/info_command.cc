// posecast-db info: what a database holds.
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "command_line.h"
#include "posecast/core/motion_database.h"
#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {
namespace {

std::string DisplayLabel(const std::string& label) { return label.empty() ? "(none)" : label; }

}  // namespace

int RunInfo(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line("info",
                   "Prints a database's format version, sequence and frame counts, frame rates, "
                   "DOF layout,\nlabels (with sequence and frame counts), subjects and "
                   "skeletons.\n",
                   "Example:\n  posecast-db info --json cmu.pcdb\n");
  std::string path;
  bool json = false, sequences = false;
  line.app().add_option("DB", path, "the database file")->type_name("")->required();
  line.app()
      .add_flag("--json", json, "print JSON (always includes the sequence list)")
      ->disable_flag_override();
  line.app()
      .add_flag("--sequences", sequences, "also list every sequence (text output)")
      ->disable_flag_override();
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(path);
  if (!db.ok()) return line.Failure(db.status(), err);

  struct Count {
    int sequences = 0;
    int64_t frames = 0;
  };
  std::map<std::string, Count> labels;
  std::set<std::string> subjects;
  std::set<double> fps_values;
  std::vector<int> skeleton_sequences(db->num_skeletons(), 0);
  for (const SequenceInfo& s : db->sequences()) {
    Count& c = labels[s.label];
    ++c.sequences;
    c.frames += s.num_frames;
    if (!s.subject.empty()) subjects.insert(s.subject);
    fps_values.insert(s.fps);
    if (s.skeleton_index >= 0 && s.skeleton_index < db->num_skeletons()) {
      ++skeleton_sequences[s.skeleton_index];
    }
  }

  if (json) {
    nlohmann::ordered_json j;
    j["path"] = path;
    j["format_version"] = db->format_version();
    j["sequences"] = db->num_sequences();
    j["frames"] = db->num_frames();
    j["fps"] = std::vector<double>(fps_values.begin(), fps_values.end());
    j["dofs"] = db->num_dofs();
    j["dof_names"] = db->dof_names();
    nlohmann::ordered_json label_json = nlohmann::ordered_json::object();
    for (const auto& [label, c] : labels) {
      label_json[label] = {{"sequences", c.sequences}, {"frames", c.frames}};
    }
    j["labels"] = label_json;
    j["subjects"] = std::vector<std::string>(subjects.begin(), subjects.end());
    j["skeletons"] = db->num_skeletons();
    nlohmann::ordered_json skeleton_list = nlohmann::ordered_json::array();
    for (int k = 0; k < db->num_skeletons(); ++k) {
      const Skeleton& sk = db->skeleton(k);
      skeleton_list.push_back({{"index", k},
                               {"name", sk.name()},
                               {"joints", sk.num_joints()},
                               {"dofs", sk.num_dofs()},
                               {"sequences", skeleton_sequences[k]}});
    }
    j["skeleton_list"] = skeleton_list;
    nlohmann::ordered_json sequence_list = nlohmann::ordered_json::array();
    for (const SequenceInfo& s : db->sequences()) {
      sequence_list.push_back({{"name", s.name},
                               {"label", s.label},
                               {"subject", s.subject},
                               {"fps", s.fps},
                               {"frames", s.num_frames},
                               {"skeleton", s.skeleton_index},
                               {"source", s.source}});
    }
    j["sequence_list"] = sequence_list;
    out << j.dump(2) << "\n";
    return kExitOk;
  }

  std::vector<std::string> fps_text;
  for (double f : fps_values) fps_text.push_back(absl::StrFormat("%g", f));
  out << absl::StrFormat("database:       %s\n", path)
      << absl::StrFormat("format version: %d\n", db->format_version())
      << absl::StrFormat("sequences:      %d\n", db->num_sequences())
      << absl::StrFormat("frames:         %d\n", db->num_frames())
      << absl::StrFormat("fps:            %s\n", absl::StrJoin(fps_text, ", "))
      << absl::StrFormat("dofs:           %d\n", db->num_dofs())
      << absl::StrFormat("dof names:      %s\n", absl::StrJoin(db->dof_names(), " "))
      << absl::StrFormat("skeletons:      %d\n", db->num_skeletons())
      << absl::StrFormat("subjects:       %s\n", absl::StrJoin(subjects, ", ")) << "labels:\n";
  for (const auto& [label, c] : labels) {
    out << absl::StrFormat("  %-16s %5d sequences %9d frames\n", DisplayLabel(label), c.sequences,
                           c.frames);
  }
  if (sequences) {
    out << "sequence list:\n";
    for (const SequenceInfo& s : db->sequences()) {
      out << absl::StrFormat("  %-32s %-14s %-24s %6g fps %7d frames  skeleton %d\n", s.name,
                             DisplayLabel(s.label), s.subject, s.fps, s.num_frames,
                             s.skeleton_index);
    }
  }
  return kExitOk;
}

}  // namespace posecast::dbtools
