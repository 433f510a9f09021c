// posecast-db export-bvh / export-amc: one database sequence → a motion file.
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "flags.h"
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

const CommandSpec& ExportBvhSpec() {
  static const CommandSpec* const kSpec = new CommandSpec{
      "export-bvh",
      "Usage: posecast-db export-bvh DB --sequence NAME --out FILE [--mirror]\n"
      "\n"
      "Writes one sequence of a database as a BVH file (lengths in centimetres; joint frames\n"
      "world-aligned, so that global joint positions are reproduced exactly).\n"
      "\n"
      "Options:\n"
      "  --sequence NAME   the sequence to export (required; see 'posecast-db info')\n"
      "  --out FILE        the BVH file to write (required)\n"
      "  --mirror          write its left/right mirror image instead (what the synthesiser\n"
      "                    learns from with --mirror-db)\n"
      "  --help            show this help\n"
      "\n"
      "Example:\n"
      "  posecast-db export-bvh cmu.pcdb --sequence 02_01 --out 02_01.bvh\n",
      {{"sequence"}, {"out"}, {"mirror", false}},
      1,
      1,
      "DB (the database file)"};
  return *kSpec;
}

const CommandSpec& ExportAmcSpec() {
  static const CommandSpec* const kSpec = new CommandSpec{
      "export-amc",
      "Usage: posecast-db export-amc DB --sequence NAME --out FILE [--asf FILE] [--mirror]\n"
      "\n"
      "Writes one sequence of a database as an AMC file (degrees, frames numbered from 1) and\n"
      "its skeleton as an ASF file. Only sequences whose skeleton came from an ASF can be\n"
      "written as AMC.\n"
      "\n"
      "Options:\n"
      "  --sequence NAME   the sequence to export (required; see 'posecast-db info')\n"
      "  --out FILE        the AMC file to write (required)\n"
      "  --asf FILE        the ASF file to write (default: FILE with the extension .asf)\n"
      "  --mirror          write its left/right mirror image instead\n"
      "  --help            show this help\n"
      "\n"
      "Example:\n"
      "  posecast-db export-amc cmu.pcdb --sequence 02_01 --out out/02_01.amc --asf out/02.asf\n",
      {{"sequence"}, {"out"}, {"asf"}, {"mirror", false}},
      1,
      1,
      "DB (the database file)"};
  return *kSpec;
}

// Opens the database and finds the sequence; on failure prints the message and returns nullopt.
std::optional<int> FindSequenceOrReport(const CommandSpec& spec, const MotionDatabase& db,
                                        const std::string& db_path, const std::string& name,
                                        std::ostream& err) {
  if (std::optional<int> s = db.FindSequence(name)) return s;
  std::vector<std::string> names;
  for (const SequenceInfo& info : db.sequences()) names.push_back(info.name);
  Failure(spec,
          absl::StrCat(db_path, ": no sequence named '", name,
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

// What both exports start from: the parsed flags and the named sequence of DB.
struct ExportInput {
  ParsedFlags flags;
  std::string name;
  std::string out_path;
  Motion motion;
};

// Parses the command line, opens the database and extracts --sequence. On failure returns
// nullopt with *exit_code set (after printing the message or --help).
std::optional<ExportInput> LoadExportInput(const CommandSpec& spec, const Args& args,
                                           std::ostream& out, std::ostream& err, int* exit_code) {
  std::optional<ParsedFlags> flags =
      ParseCommandLine(spec, args, {"sequence", "out"}, out, err, exit_code);
  if (!flags) return std::nullopt;
  const std::string& db_path = flags->positional[0];
  absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(db_path);
  if (!db.ok()) {
    *exit_code = Failure(spec, db.status(), err);
    return std::nullopt;
  }
  const std::string name = *flags->Value("sequence");
  const std::optional<int> s = FindSequenceOrReport(spec, *db, db_path, name, err);
  if (!s) {
    *exit_code = kExitFailure;
    return std::nullopt;
  }
  ExportInput input{*flags, name, *flags->Value("out"), db->ExtractMotion(*s)};
  if (flags->Has("mirror")) {
    absl::StatusOr<Motion> mirrored = MirrorMotion(input.motion);
    if (!mirrored.ok()) {
      *exit_code = Failure(spec, mirrored.status(), err);
      return std::nullopt;
    }
    input.motion = *std::move(mirrored);
  }
  return input;
}

}  // namespace

int RunExportBvh(const Args& args, std::ostream& out, std::ostream& err) {
  const CommandSpec& spec = ExportBvhSpec();
  int exit_code = kExitOk;
  std::optional<ExportInput> input = LoadExportInput(spec, args, out, err, &exit_code);
  if (!input) return exit_code;
  const Motion& motion = input->motion;
  const std::string& name = input->name;
  const std::string& out_path = input->out_path;
  if (absl::Status st = WriteOutput(out_path, WriteBvh(motion)); !st.ok()) {
    return Failure(spec, st, err);
  }
  out << "wrote " << out_path << ": sequence " << name << ", " << motion.num_frames()
      << " frames at " << motion.fps << " fps\n";
  return kExitOk;
}

int RunExportAmc(const Args& args, std::ostream& out, std::ostream& err) {
  const CommandSpec& spec = ExportAmcSpec();
  int exit_code = kExitOk;
  std::optional<ExportInput> input = LoadExportInput(spec, args, out, err, &exit_code);
  if (!input) return exit_code;
  const Motion& motion = input->motion;
  const std::string& name = input->name;
  const std::string& out_path = input->out_path;
  const ParsedFlags* flags = &input->flags;
  std::string asf_path;
  if (auto v = flags->Value("asf")) {
    asf_path = *v;
  } else {
    std::filesystem::path p(out_path);
    asf_path = p.extension() == ".amc" ? p.replace_extension(".asf").string() : out_path + ".asf";
  }
  absl::StatusOr<std::string> amc = WriteAmc(motion);
  if (!amc.ok()) {
    return Failure(spec,
                   absl::StrCat("sequence '", name,
                                "' cannot be written as AMC: its skeleton has no ASF data (was it "
                                "imported from BVH? use export-bvh): ",
                                amc.status().message()),
                   err);
  }
  absl::StatusOr<std::string> asf = WriteAsf(motion.skeleton);
  if (!asf.ok()) {
    return Failure(spec,
                   absl::StrCat("sequence '", name, "': its skeleton cannot be written as ASF: ",
                                asf.status().message()),
                   err);
  }
  if (absl::Status st = WriteOutput(asf_path, *asf); !st.ok()) {
    return Failure(spec, st, err);
  }
  if (absl::Status st = WriteOutput(out_path, *amc); !st.ok()) {
    return Failure(spec, st, err);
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
