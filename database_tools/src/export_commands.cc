// posecast-db export-bvh / export-amc: one database sequence → a motion file.
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "command_line.h"
#include "inputs.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"
#include "posecast/core/mirror.h"
#include "posecast/core/motion_database.h"
#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {
namespace {

// What both exports take: DB, --sequence, --out and --mirror (export-amc also --asf).
struct ExportFlags {
  std::string db_path;
  std::string name;
  std::string out_path;
  bool mirror = false;
};

void DefineExportFlags(CLI::App& app, ExportFlags* flags, const std::string& out_help,
                       const std::string& mirror_help) {
  app.add_option("DB", flags->db_path, "the database file")->type_name("")->required();
  app.add_option("--sequence", flags->name, "the sequence to export (see 'posecast-db info')")
      ->type_name("NAME")
      ->required();
  app.add_option("--out", flags->out_path, out_help)->type_name("FILE")->required();
  app.add_flag("--mirror", flags->mirror, mirror_help)->disable_flag_override();
}

// Opens the database and finds the sequence; on failure prints the message and returns nullopt.
std::optional<int> FindSequenceOrReport(const CommandLine& line, const MotionDatabase& db,
                                        const std::string& db_path, const std::string& name,
                                        std::ostream& err) {
  if (std::optional<int> s = db.FindSequence(name)) return s;
  std::vector<std::string> names;
  for (const SequenceInfo& info : db.sequences()) names.push_back(info.name);
  line.Failure(absl::StrCat(db_path, ": no sequence named '", name,
                            "'; close names: ", absl::StrJoin(CloseNames(name, names), ", ")),
               err);
  return std::nullopt;
}

// Writes a file, creating its folder first.
absl::Status WriteOutput(const std::string& path, std::string_view bytes) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(parent, ec);
    if (ec) {
      return absl::UnavailableError(
          absl::StrCat(path, ": cannot create folder ", parent.string(), ": ", ec.message()));
    }
  }
  return WriteFileBytes(path, bytes);
}

// Opens the database and extracts --sequence (mirrored with --mirror). On failure returns
// nullopt with *exit_code set after printing the message.
std::optional<Motion> LoadExportMotion(const CommandLine& line, const ExportFlags& flags,
                                       std::ostream& err, int* exit_code) {
  absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(flags.db_path);
  if (!db.ok()) {
    *exit_code = line.Failure(db.status(), err);
    return std::nullopt;
  }
  const std::optional<int> s = FindSequenceOrReport(line, *db, flags.db_path, flags.name, err);
  if (!s) {
    *exit_code = kExitFailure;
    return std::nullopt;
  }
  Motion motion = db->ExtractMotion(*s);
  if (flags.mirror) {
    absl::StatusOr<Motion> mirrored = MirrorMotion(motion);
    if (!mirrored.ok()) {
      *exit_code = line.Failure(mirrored.status(), err);
      return std::nullopt;
    }
    motion = *std::move(mirrored);
  }
  return motion;
}

}  // namespace

int RunExportBvh(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line("export-bvh",
                   "Writes one sequence of a database as a BVH file (lengths in centimetres; "
                   "joint frames\nworld-aligned, so that global joint positions are reproduced "
                   "exactly).\n",
                   "Example:\n  posecast-db export-bvh cmu.pcdb --sequence 02_01 --out "
                   "02_01.bvh\n");
  ExportFlags flags;
  DefineExportFlags(line.app(), &flags, "the BVH file to write",
                    "write its left/right mirror image instead (what the synthesiser\n"
                    "learns from with --mirror-db)");
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  int exit_code = kExitOk;
  const std::optional<Motion> motion = LoadExportMotion(line, flags, err, &exit_code);
  if (!motion) return exit_code;
  if (absl::Status st = WriteOutput(flags.out_path, WriteBvh(*motion)); !st.ok()) {
    return line.Failure(st, err);
  }
  out << "wrote " << flags.out_path << ": sequence " << flags.name << ", " << motion->num_frames()
      << " frames at " << motion->fps << " fps\n";
  return kExitOk;
}

int RunExportAmc(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line("export-amc",
                   "Writes one sequence of a database as an AMC file (degrees, frames numbered "
                   "from 1) and\nits skeleton as an ASF file. Only sequences whose skeleton "
                   "came from an ASF can be\nwritten as AMC.\n",
                   "Example:\n  posecast-db export-amc cmu.pcdb --sequence 02_01 --out "
                   "out/02_01.amc --asf out/02.asf\n");
  ExportFlags flags;
  std::optional<std::string> asf_flag;
  DefineExportFlags(line.app(), &flags, "the AMC file to write",
                    "write its left/right mirror image instead");
  line.app()
      .add_option("--asf", asf_flag,
                  "the ASF file to write (default: FILE with the extension .asf)")
      ->type_name("FILE");
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  int exit_code = kExitOk;
  const std::optional<Motion> loaded = LoadExportMotion(line, flags, err, &exit_code);
  if (!loaded) return exit_code;
  const Motion& motion = *loaded;
  const std::string& name = flags.name;
  const std::string& out_path = flags.out_path;
  std::string asf_path;
  if (asf_flag) {
    asf_path = *asf_flag;
  } else {
    std::filesystem::path p(out_path);
    asf_path = p.extension() == ".amc" ? p.replace_extension(".asf").string() : out_path + ".asf";
  }
  absl::StatusOr<std::string> amc = WriteAmc(motion);
  if (!amc.ok()) {
    return line.Failure(
        absl::StrCat("sequence '", name,
                     "' cannot be written as AMC: its skeleton has no ASF data (was it "
                     "imported from BVH? use export-bvh): ",
                     amc.status().message()),
        err);
  }
  absl::StatusOr<std::string> asf = WriteAsf(motion.skeleton);
  if (!asf.ok()) {
    return line.Failure(
        absl::StrCat("sequence '", name,
                     "': its skeleton cannot be written as ASF: ", asf.status().message()),
        err);
  }
  if (absl::Status st = WriteOutput(asf_path, *asf); !st.ok()) {
    return line.Failure(st, err);
  }
  if (absl::Status st = WriteOutput(out_path, *amc); !st.ok()) {
    return line.Failure(st, err);
  }
  out << "wrote " << out_path << " and " << asf_path << ": sequence " << name << ", "
      << motion.num_frames() << " frames at " << motion.fps << " fps\n";
  if (motion.fps != kCmuAmcFps) {
    // AMC has no frame-rate field; readers assume the CMU rate.
    out << "note: AMC files carry no frame rate and are read as " << kCmuAmcFps
        << " fps by default; read it back with --amc-fps " << motion.fps << "\n";
  }
  return kExitOk;
}

}  // namespace posecast::dbtools
