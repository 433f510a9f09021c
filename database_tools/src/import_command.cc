// posecast-db import: motion files and folders → a database file, written atomically.
#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <system_error>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "command_line.h"
#include "inputs.h"
#include "posecast/core/file_io.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/resample.h"
#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {
namespace fs = std::filesystem;
int RunImport(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line(
      "import",
      "Imports motion files into a motion database. Each PATH is a file or a folder (searched\n"
      "recursively, in sorted order): *.asf are skeletons, *.amc / *.amc.gz motions (an AMC uses\n"
      "NN.asf from its own folder, NN being its name up to the first '_', else the only .asf\n"
      "there), *.bvh / *.bvh.gz motions. Other files in folders are skipped. Every motion is\n"
      "resampled to --fps. Nothing is written unless every file imports, or, with\n"
      "--skip-invalid, unless at least one does (each file skipped is listed with why).\n"
      "\n"
      "Labels: --label applies to every sequence; otherwise --labels TSV; otherwise a\n"
      "MANIFEST.tsv in the file's folder or any ancestor (columns path, behaviour, subject, by\n"
      "header name; paths relative to the table). Unlabelled sequences get an empty label and\n"
      "the subject CMU-NN (AMC, from its ASF) or the name of the BVH's folder.\n",
      "Example:\n  posecast-db import --out cmu.pcdb --fps 40 ../shared/data/cmu\n");
  CLI::App& app = line.app();
  std::vector<std::string> paths;
  std::string out_path;
  double fps = 40.0;
  std::optional<std::string> fixed_label, labels_path;
  bool append = false, json = false, skip_invalid = false;
  MotionLoadOptions load;
  app.add_option("PATH", paths, "files or folders to import")->type_name("")->required();
  app.add_option("--out", out_path, "database file to write")->type_name("DB")->required();
  app.add_option("--fps", fps, "frame rate of the database")
      ->type_name("N")
      ->transform(PositiveNumber())
      ->capture_default_str();
  app.add_option("--label", fixed_label, "behaviour label for every imported sequence")
      ->type_name("L");
  app.add_option("--labels", labels_path, "table of path → behaviour (and subject)")
      ->type_name("TSV");
  app.add_flag("--append", append, "add to the existing DB instead of replacing it")
      ->disable_flag_override();
  app.add_option("--amc-fps", load.amc_fps, "frame rate of the AMC files (CMU: 120)")
      ->type_name("N")
      ->transform(PositiveNumber())
      ->capture_default_str();
  app.add_option("--bvh-length-to-m", load.bvh_length_to_m,
                 "metres per BVH length unit (0.01: centimetres)")
      ->type_name("S")
      ->transform(PositiveNumber())
      ->capture_default_str();
  app.add_flag("--skip-invalid", skip_invalid,
               "skip a file that does not import (listed with the reason in the summary and\n"
               "--json) instead of failing the whole import")
      ->disable_flag_override();
  app.add_flag("--json", json, "print the summary as JSON")->disable_flag_override();
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  if (out_path.empty()) return line.UsageError("flag '--out' needs a non-empty value", err);
  std::optional<LabelTable> label_table;
  if (labels_path) {
    absl::StatusOr<LabelTable> table = LabelTable::Read(*labels_path);
    if (!table.ok()) return line.Failure(table.status(), err);
    label_table = *std::move(table);
  }

  absl::StatusOr<ExpandedInputs> expanded = ExpandInputPaths(paths);
  if (!expanded.ok()) return line.Failure(expanded.status(), err);
  const std::vector<InputFile>& inputs = expanded->files;
  const int skipped = expanded->skipped;

  MotionDatabaseBuilder builder;
  if (append) {
    absl::StatusOr<MotionDatabase> existing = MotionDatabase::Open(out_path);
    if (!existing.ok()) {
      return line.Failure(absl::StrCat("--append: ", existing.status().message()), err);
    }
    if (absl::Status s = builder.AddAll(*existing); !s.ok()) {
      return line.Failure(absl::StrCat(out_path, ": ", s.message()), err);
    }
  }
  const int sequences_before = builder.num_sequences();
  const int64_t frames_before = builder.num_frames();

  SkeletonCache skeletons;
  ManifestLookup manifests;
  int skeleton_files = 0;
  int motion_files = 0;
  // --skip-invalid: the files left out (path, the error that would have ended the import, which
  // names the file).
  std::vector<std::pair<std::string, std::string>> invalid;
  const auto reject = [&](const std::string& path, const absl::Status& status) {
    if (!skip_invalid) return false;
    invalid.emplace_back(path, std::string(status.message()));
    return true;
  };
  for (const InputFile& input : inputs) {
    if (input.kind == InputKind::kAsf) {
      // Parsed now so that a broken skeleton is reported even when no AMC uses it.
      absl::StatusOr<const Skeleton*> skeleton = skeletons.Get(input.path);
      if (!skeleton.ok()) {
        if (reject(input.path, skeleton.status())) continue;
        return line.Failure(skeleton.status(), err);
      }
      ++skeleton_files;
      continue;
    }
    std::string asf_path;
    absl::StatusOr<Motion> motion = LoadMotionFile(input.path, &skeletons, load, &asf_path);
    if (!motion.ok()) {
      if (reject(input.path, motion.status())) continue;
      return line.Failure(motion.status(), err);
    }
    absl::StatusOr<Motion> resampled = Resample(*motion, fps);
    if (!resampled.ok()) {
      const absl::Status named(resampled.status().code(),
                               absl::StrCat(input.path, ": ", resampled.status().message()));
      if (reject(input.path, named)) continue;
      return line.Failure(named, err);
    }

    std::string label, subject;
    const LabelEntry* entry = nullptr;
    if (label_table) {
      entry = label_table->Find(NormalPath(input.path));
    } else if (!fixed_label) {
      absl::StatusOr<const LabelEntry*> found = manifests.Find(input.path);
      if (!found.ok()) return line.Failure(found.status(), err);
      entry = *found;
    }
    if (entry != nullptr) {
      label = entry->behaviour;
      subject = entry->subject;
    }
    if (fixed_label) label = *fixed_label;
    if (subject.empty()) {
      subject = input.kind == InputKind::kAmc
                    ? "CMU-" + StemOf(asf_path)
                    : fs::path(NormalPath(input.path)).parent_path().filename().string();
    }
    if (absl::Status s = builder.Add(*resampled, label, subject, input.path); !s.ok()) {
      const absl::Status named(s.code(), absl::StrCat(input.path, ": ", s.message()));
      if (reject(input.path, named)) continue;
      return line.Failure(named, err);
    }
    ++motion_files;
  }

  const int added = builder.num_sequences() - sequences_before;
  const int64_t frames_added = builder.num_frames() - frames_before;
  if (builder.num_sequences() == 0) {
    if (!invalid.empty()) {
      return line.Failure(
          absl::StrCat("no file imported: --skip-invalid left out all ", invalid.size(),
                       " (the first: ", invalid.front().second, "); nothing written"),
          err);
    }
    return line.Failure("no motion files (.amc or .bvh) found in the given paths; nothing written",
                        err);
  }
  absl::StatusOr<std::string> bytes = builder.Serialize();
  if (!bytes.ok()) return line.Failure(bytes.status(), err);
  if (absl::Status s = WriteFileBytes(out_path, *bytes); !s.ok()) {
    return line.Failure(s, err);
  }

  if (json) {
    nlohmann::ordered_json j;
    j["out"] = out_path;
    j["sequences_added"] = added;
    j["frames_added"] = frames_added;
    j["motion_files"] = motion_files;
    j["skeleton_files"] = skeleton_files;
    j["skipped"] = skipped;
    j["invalid_skipped"] = invalid.size();
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const auto& [path, why] : invalid) list.push_back({{"path", path}, {"error", why}});
    j["invalid"] = list;
    j["sequences"] = builder.num_sequences();
    j["frames"] = builder.num_frames();
    j["fps"] = fps;
    out << j.dump(2) << "\n";
  } else {
    out << absl::StrFormat(
        "imported %d sequences (%d frames at %g fps) from %d motion files and %d skeleton "
        "files; skipped %d other files\n"
        "wrote %s: %d sequences, %d frames\n",
        added, frames_added, fps, motion_files, skeleton_files, skipped, out_path,
        builder.num_sequences(), builder.num_frames());
    if (!invalid.empty()) {
      out << absl::StrFormat("left out %d invalid files (--skip-invalid):\n", invalid.size());
      for (const auto& entry : invalid) out << "  " << entry.second << "\n";  // names the file
    }
  }
  return kExitOk;
}

}  // namespace posecast::dbtools
