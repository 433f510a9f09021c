#include "posecast/core/motion_database.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cassert>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "posecast/core/database_format.h"

namespace posecast {

using pcdb::AlignUp;
using pcdb::kHeaderSize;

namespace {

// ---------------------------------------------------------------------------------------------
// Writing.

class ByteWriter {
 public:
  template <typename T>
  void Put(T value) {
    static_assert(std::is_trivially_copyable_v<T>);
    const size_t at = bytes_.size();
    bytes_.resize(at + sizeof(T));
    std::memcpy(bytes_.data() + at, &value, sizeof(T));
  }
  void PutZeros(size_t n) { bytes_.append(n, '\0'); }
  void PadTo(size_t alignment) { PutZeros(AlignUp(bytes_.size(), alignment) - bytes_.size()); }
  template <typename T>
  void PutAt(size_t at, T value) {
    std::memcpy(bytes_.data() + at, &value, sizeof(T));
  }
  size_t size() const { return bytes_.size(); }
  std::string& bytes() { return bytes_; }

 private:
  std::string bytes_;
};

class StringTable {
 public:
  struct Ref {
    uint32_t offset;
    uint32_t length;
  };
  Ref Intern(const std::string& s) {
    auto it = refs_.find(s);
    if (it != refs_.end()) return it->second;
    const Ref ref{static_cast<uint32_t>(bytes_.size()), static_cast<uint32_t>(s.size())};
    bytes_ += s;
    refs_.emplace(s, ref);
    return ref;
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
  std::unordered_map<std::string, Ref> refs_;
};

void PutRef(ByteWriter& w, StringTable::Ref ref) {
  w.Put<uint32_t>(ref.offset);
  w.Put<uint32_t>(ref.length);
}
void PutVec3(ByteWriter& w, const Eigen::Vector3d& v) {
  for (int i = 0; i < 3; ++i) w.Put<double>(v[i]);
}

void WriteSkeleton(const Skeleton& skeleton, StringTable& strings, ByteWriter& w) {
  const RawSkeleton& raw = skeleton.raw();
  PutRef(w, strings.Intern(raw.name));
  w.Put<double>(raw.units.length_to_m);
  w.Put<uint32_t>(static_cast<uint32_t>(raw.joints.size()));
  w.Put<uint32_t>(static_cast<uint32_t>(raw.end_sites.size()));
  w.Put<uint32_t>(static_cast<uint32_t>(skeleton.num_dofs()));
  w.Put<uint8_t>(raw.units.angles_in_degrees ? 1 : 0);
  w.PutZeros(3);
  for (const RawJoint& joint : raw.joints) {
    PutRef(w, strings.Intern(joint.name));
    w.Put<int32_t>(joint.parent);
    w.Put<uint8_t>(static_cast<uint8_t>(joint.rotation_order));
    w.Put<uint8_t>(static_cast<uint8_t>(joint.dofs.size()));
    w.Put<uint8_t>(joint.asf ? 1 : 0);
    w.Put<uint8_t>(joint.asf ? static_cast<uint8_t>(joint.asf->axis_order) : 0);
    PutVec3(w, joint.offset_m);
    w.Put<double>(joint.pre_rotation.w());
    w.Put<double>(joint.pre_rotation.x());
    w.Put<double>(joint.pre_rotation.y());
    w.Put<double>(joint.pre_rotation.z());
    if (joint.asf) {
      w.Put<int32_t>(joint.asf->id);
      w.Put<uint32_t>(0);
      PutVec3(w, joint.asf->direction);
      w.Put<double>(joint.asf->length_m);
      PutVec3(w, joint.asf->axis_rad);
    } else {
      w.PutZeros(pcdb::kJointRecordSize - 72);
    }
  }
  for (const RawJoint& joint : raw.joints) {
    for (const RawDof& dof : joint.dofs) {
      w.Put<uint8_t>(static_cast<uint8_t>(dof.type));
      w.PutZeros(7);
      w.Put<double>(dof.limit_min);
      w.Put<double>(dof.limit_max);
    }
  }
  for (const RawEndSite& site : raw.end_sites) {
    PutRef(w, strings.Intern(site.name));
    w.Put<int32_t>(site.parent);
    w.Put<uint32_t>(0);
    PutVec3(w, site.offset_m);
  }
}

// Everything before the poses (header, string table, skeletons, sequences, padding), with the
// checksum field filled in over those bytes followed by `poses`.
std::string BuildPrefix(const std::vector<Skeleton>& skeletons,
                        const std::vector<SequenceInfo>& sequences, std::span<const float> poses) {
  StringTable strings;
  ByteWriter skeleton_bytes;
  for (const Skeleton& s : skeletons) WriteSkeleton(s, strings, skeleton_bytes);
  ByteWriter sequence_bytes;
  for (const SequenceInfo& seq : sequences) {
    PutRef(sequence_bytes, strings.Intern(seq.name));
    PutRef(sequence_bytes, strings.Intern(seq.label));
    PutRef(sequence_bytes, strings.Intern(seq.subject));
    PutRef(sequence_bytes, strings.Intern(seq.source));
    sequence_bytes.Put<uint32_t>(static_cast<uint32_t>(seq.skeleton_index));
    sequence_bytes.Put<uint32_t>(0);
    sequence_bytes.Put<double>(seq.fps);
    sequence_bytes.Put<uint64_t>(static_cast<uint64_t>(seq.first_frame));
    sequence_bytes.Put<uint64_t>(static_cast<uint64_t>(seq.num_frames));
  }
  const uint32_t num_dofs = static_cast<uint32_t>(skeletons.front().num_dofs());
  const uint64_t num_frames = poses.size() / num_dofs;

  ByteWriter w;
  w.PutZeros(kHeaderSize);
  const uint64_t strings_offset = w.size();
  w.bytes() += strings.bytes();
  w.PadTo(pcdb::kSectionAlignment);
  const uint64_t skeletons_offset = w.size();
  w.bytes() += skeleton_bytes.bytes();
  w.PadTo(pcdb::kSectionAlignment);
  const uint64_t sequences_offset = w.size();
  w.bytes() += sequence_bytes.bytes();
  w.PadTo(pcdb::kPosesAlignment);
  const uint64_t poses_offset = w.size();
  const uint64_t poses_size = poses.size() * sizeof(float);

  std::memcpy(w.bytes().data(), pcdb::kDbMagic.data(), pcdb::kDbMagic.size());
  w.PutAt<uint32_t>(pcdb::kOffVersion, kDatabaseFormatVersion);
  w.PutAt<uint32_t>(pcdb::kOffHeaderSize, static_cast<uint32_t>(kHeaderSize));
  w.PutAt<uint32_t>(pcdb::kOffFlags, 0);
  w.PutAt<uint32_t>(pcdb::kOffNumDofs, num_dofs);
  w.PutAt<uint64_t>(pcdb::kOffNumFrames, num_frames);
  w.PutAt<uint32_t>(pcdb::kOffNumSequences, static_cast<uint32_t>(sequences.size()));
  w.PutAt<uint32_t>(pcdb::kOffNumSkeletons, static_cast<uint32_t>(skeletons.size()));
  w.PutAt<uint64_t>(pcdb::kOffStringsOffset, strings_offset);
  w.PutAt<uint64_t>(pcdb::kOffStringsOffset + 8, strings.bytes().size());
  w.PutAt<uint64_t>(pcdb::kOffSkeletonsOffset, skeletons_offset);
  w.PutAt<uint64_t>(pcdb::kOffSkeletonsOffset + 8, skeleton_bytes.size());
  w.PutAt<uint64_t>(pcdb::kOffSequencesOffset, sequences_offset);
  w.PutAt<uint64_t>(pcdb::kOffSequencesOffset + 8, sequence_bytes.size());
  w.PutAt<uint64_t>(pcdb::kOffPosesOffset, poses_offset);
  w.PutAt<uint64_t>(pcdb::kOffPosesOffset + 8, poses_size);
  w.PutAt<uint64_t>(pcdb::kOffFileSize, poses_offset + poses_size);

  // The checksum field is still zero here, which is how the checksum reads it.
  pcdb::Xxh64 hash;
  hash.Update(w.bytes().data(), w.size());
  hash.Update(poses.data(), poses_size);
  w.PutAt<uint64_t>(pcdb::kOffChecksum, hash.Digest());
  return std::move(w.bytes());
}

// Bitwise equality, so that deduplication never merges skeletons that serialize differently.
bool SameBits(double a, double b) {
  return std::bit_cast<uint64_t>(a) == std::bit_cast<uint64_t>(b);
}
bool SameBits(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return SameBits(a.x(), b.x()) && SameBits(a.y(), b.y()) && SameBits(a.z(), b.z());
}

bool IdenticalSkeletons(const Skeleton& sa, const Skeleton& sb) {
  const RawSkeleton& a = sa.raw();
  const RawSkeleton& b = sb.raw();
  // Names are not compared: two files of the same body (BVH skeletons are named after their
  // file) share one stored skeleton.
  if (!SameBits(a.units.length_to_m, b.units.length_to_m) ||
      a.units.angles_in_degrees != b.units.angles_in_degrees ||
      a.joints.size() != b.joints.size() || a.end_sites.size() != b.end_sites.size()) {
    return false;
  }
  for (size_t j = 0; j < a.joints.size(); ++j) {
    const RawJoint& ja = a.joints[j];
    const RawJoint& jb = b.joints[j];
    if (ja.name != jb.name || ja.parent != jb.parent || !SameBits(ja.offset_m, jb.offset_m) ||
        !SameBits(ja.pre_rotation.w(), jb.pre_rotation.w()) ||
        !SameBits(ja.pre_rotation.vec(), jb.pre_rotation.vec()) ||
        ja.rotation_order != jb.rotation_order || ja.dofs.size() != jb.dofs.size() ||
        ja.asf.has_value() != jb.asf.has_value()) {
      return false;
    }
    for (size_t d = 0; d < ja.dofs.size(); ++d) {
      if (ja.dofs[d].type != jb.dofs[d].type ||
          !SameBits(ja.dofs[d].limit_min, jb.dofs[d].limit_min) ||
          !SameBits(ja.dofs[d].limit_max, jb.dofs[d].limit_max)) {
        return false;
      }
    }
    if (ja.asf) {
      const AsfBone& x = *ja.asf;
      const AsfBone& y = *jb.asf;
      if (x.id != y.id || !SameBits(x.direction, y.direction) ||
          !SameBits(x.length_m, y.length_m) || !SameBits(x.axis_rad, y.axis_rad) ||
          x.axis_order != y.axis_order) {
        return false;
      }
    }
  }
  for (size_t e = 0; e < a.end_sites.size(); ++e) {
    const RawEndSite& ea = a.end_sites[e];
    const RawEndSite& eb = b.end_sites[e];
    if (ea.name != eb.name || ea.parent != eb.parent || !SameBits(ea.offset_m, eb.offset_m)) {
      return false;
    }
  }
  return true;
}

absl::Status WriteAtomically(const std::string& path, std::string_view prefix,
                             std::span<const float> poses) {
  const std::string temp = absl::StrCat(path, ".tmp.", ::getpid());
  std::FILE* file = std::fopen(temp.c_str(), "wb");
  if (file == nullptr) {
    return absl::PermissionDeniedError(
        absl::StrCat(path, ": cannot create ", temp, ": ", std::strerror(errno)));
  }
  bool ok = std::fwrite(prefix.data(), 1, prefix.size(), file) == prefix.size();
  if (ok && !poses.empty()) {
    ok = std::fwrite(poses.data(), sizeof(float), poses.size(), file) == poses.size();
  }
  ok = std::fflush(file) == 0 && ok;
  ok = ::fsync(::fileno(file)) == 0 && ok;
  const int err = errno;
  ok = std::fclose(file) == 0 && ok;
  if (!ok) {
    std::remove(temp.c_str());
    return absl::DataLossError(absl::StrCat(path, ": write failed: ", std::strerror(err)));
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    const int rename_err = errno;
    std::remove(temp.c_str());
    return absl::PermissionDeniedError(
        absl::StrCat(path, ": cannot rename into place: ", std::strerror(rename_err)));
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------
// Reading. Every read is bounds-checked against the image before it happens.

absl::Status ErrorAt(absl::string_view source, uint64_t offset, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(source, ": offset ", offset, ": ", what));
}

class Image {
 public:
  Image(const unsigned char* data, size_t size) : data_(data), size_(size) {}
  size_t size() const { return size_; }
  const unsigned char* data() const { return data_; }
  // Callers guarantee at + sizeof(T) <= size().
  template <typename T>
  T Get(uint64_t at) const {
    assert(at + sizeof(T) <= size_);
    T value;
    std::memcpy(&value, data_ + at, sizeof(T));
    return value;
  }

 private:
  const unsigned char* data_;
  size_t size_;
};

struct Section {
  const char* name;
  size_t field;  // header offset of its offset field
  uint64_t offset;
  uint64_t size;
  uint64_t alignment;
};

std::string Printable(std::string_view bytes) {
  std::string out;
  for (unsigned char c : bytes) {
    if (c >= 0x20 && c < 0x7f && c != '\\' && c != '"') {
      out.push_back(static_cast<char>(c));
    } else {
      absl::StrAppendFormat(&out, "\\x%02x", c);
    }
  }
  return out;
}

// A reader of the records of one section, with errors that name the byte offset.
class SectionReader {
 public:
  SectionReader(const Image& image, const Section& section, const std::string& source)
      : image_(image),
        end_(section.offset + section.size),
        pos_(section.offset),
        name_(section.name),
        source_(source) {}

  uint64_t pos() const { return pos_; }
  uint64_t remaining() const { return end_ - pos_; }
  // Starts a record of `size` bytes at pos(); fails when it does not fit in the section.
  absl::Status Begin(uint64_t size, absl::string_view what) {
    if (size > remaining()) {
      return ErrorAt(source_, pos_,
                     absl::StrCat(what, " (", size, " bytes) extends beyond the end of the ", name_,
                                  " section (", remaining(), " bytes left)"));
    }
    record_ = pos_;
    pos_ += size;
    return absl::OkStatus();
  }
  uint64_t record() const { return record_; }
  template <typename T>
  T Field(uint64_t at) const {
    return image_.Get<T>(record_ + at);
  }
  Eigen::Vector3d Vec3(uint64_t at) const {
    return {Field<double>(at), Field<double>(at + 8), Field<double>(at + 16)};
  }

 private:
  const Image& image_;
  uint64_t end_;
  uint64_t pos_;
  uint64_t record_ = 0;
  const char* name_;
  const std::string& source_;
};

struct Parsed {
  uint32_t version = 0;
  int num_dofs = 0;
  int64_t num_frames = 0;
  uint64_t poses_offset = 0;
  std::vector<Skeleton> skeletons;
  std::vector<SequenceInfo> sequences;
  std::unordered_map<std::string, int> by_name;
};

class Validator {
 public:
  Validator(const Image& image, std::string_view source) : image_(image), source_(source) {}

  absl::StatusOr<Parsed> Run() {
    if (absl::Status s = CheckHeader(); !s.ok()) return s;
    if (absl::Status s = CheckSections(); !s.ok()) return s;
    if (absl::Status s = ReadSkeletons(); !s.ok()) return s;
    if (absl::Status s = ReadSequences(); !s.ok()) return s;
    // Last, so that structural damage gets its specific message first.
    const uint64_t stored = image_.Get<uint64_t>(pcdb::kOffChecksum);
    const uint64_t computed =
        pcdb::DatabaseChecksum(std::span<const unsigned char>(image_.data(), image_.size()));
    if (stored != computed) {
      return Error(pcdb::kOffChecksum,
                   absl::StrFormat("checksum mismatch: stored 0x%016x, computed 0x%016x (the "
                                   "file is corrupt)",
                                   stored, computed));
    }
    return std::move(parsed_);
  }

 private:
  absl::Status Error(uint64_t offset, absl::string_view what) const {
    return ErrorAt(source_, offset, what);
  }

  absl::Status CheckHeader() {
    const size_t size = image_.size();
    const std::string_view magic = pcdb::kDbMagic;
    const size_t magic_bytes = std::min(size, magic.size());
    const std::string_view got(reinterpret_cast<const char*>(image_.data()), magic_bytes);
    if (got != magic.substr(0, magic_bytes)) {
      std::string hint;
      if (got.starts_with("PCDB")) {
        hint = " (line endings were converted: was the file transferred in text mode?)";
      }
      return Error(0, absl::StrCat("bad magic \"", Printable(got), "\", expected \"",
                                   Printable(magic), "\" (not a posecast motion database)", hint));
    }
    if (size < kHeaderSize) {
      return Error(size, absl::StrCat("file truncated: ", size, " bytes, but the header alone has ",
                                      kHeaderSize));
    }
    parsed_.version = image_.Get<uint32_t>(pcdb::kOffVersion);
    if (parsed_.version != kDatabaseFormatVersion) {
      return Error(pcdb::kOffVersion,
                   absl::StrCat("unsupported format version ", parsed_.version,
                                " (this build reads version ", kDatabaseFormatVersion, ")"));
    }
    const uint32_t header_size = image_.Get<uint32_t>(pcdb::kOffHeaderSize);
    if (header_size != kHeaderSize) {
      return Error(pcdb::kOffHeaderSize, absl::StrCat("header size ", header_size, ", expected ",
                                                      kHeaderSize, " for format version 1"));
    }
    const uint64_t file_size = image_.Get<uint64_t>(pcdb::kOffFileSize);
    if (file_size != size) {
      return Error(pcdb::kOffFileSize,
                   size < file_size
                       ? absl::StrCat("file truncated: the header says ", file_size,
                                      " bytes, the file has ", size)
                       : absl::StrCat("the header says ", file_size, " bytes, but the file has ",
                                      size, " (trailing data)"));
    }
    const uint32_t flags = image_.Get<uint32_t>(pcdb::kOffFlags);
    if (flags != 0) {
      return Error(pcdb::kOffFlags,
                   absl::StrFormat("unknown flags 0x%08x (version 1 defines none)", flags));
    }
    const uint64_t reserved = image_.Get<uint64_t>(pcdb::kOffReserved);
    if (reserved != 0) return Error(pcdb::kOffReserved, "reserved field is not zero");

    const uint32_t num_dofs = image_.Get<uint32_t>(pcdb::kOffNumDofs);
    // 6 DOFs per joint at most; the bound keeps int arithmetic safe far beyond real skeletons.
    if (num_dofs == 0 || num_dofs > (1u << 24)) {
      return Error(pcdb::kOffNumDofs,
                   absl::StrCat("num_dofs ", num_dofs, " is out of range [1, ", 1u << 24, "]"));
    }
    parsed_.num_dofs = static_cast<int>(num_dofs);
    const uint64_t num_frames = image_.Get<uint64_t>(pcdb::kOffNumFrames);
    if (num_frames == 0) return Error(pcdb::kOffNumFrames, "num_frames is 0");
    num_sequences_ = image_.Get<uint32_t>(pcdb::kOffNumSequences);
    if (num_sequences_ == 0) return Error(pcdb::kOffNumSequences, "num_sequences is 0");
    num_skeletons_ = image_.Get<uint32_t>(pcdb::kOffNumSkeletons);
    if (num_skeletons_ == 0 || num_skeletons_ > num_sequences_) {
      return Error(pcdb::kOffNumSkeletons,
                   absl::StrCat("num_skeletons ", num_skeletons_, " is out of range [1, ",
                                num_sequences_, "] (every skeleton belongs to a sequence)"));
    }
    num_frames_ = num_frames;
    return absl::OkStatus();
  }

  absl::Status CheckSections() {
    const uint64_t size = image_.size();
    sections_ = {{
        {"string table", pcdb::kOffStringsOffset, 0, 0, pcdb::kSectionAlignment},
        {"skeletons", pcdb::kOffSkeletonsOffset, 0, 0, pcdb::kSectionAlignment},
        {"sequences", pcdb::kOffSequencesOffset, 0, 0, pcdb::kSectionAlignment},
        {"poses", pcdb::kOffPosesOffset, 0, 0, pcdb::kPosesAlignment},
    }};
    for (Section& s : sections_) {
      s.offset = image_.Get<uint64_t>(s.field);
      s.size = image_.Get<uint64_t>(s.field + 8);
      if (s.offset < kHeaderSize || s.offset > size || s.size > size - s.offset) {
        return Error(s.field, absl::StrCat("section '", s.name, "' [offset ", s.offset, ", size ",
                                           s.size, "] lies outside the file (", kHeaderSize,
                                           "-byte header, ", size, " bytes in all)"));
      }
      if (s.offset % s.alignment != 0) {
        return Error(s.field, absl::StrCat("section '", s.name, "' offset ", s.offset,
                                           " is not a multiple of ", s.alignment));
      }
    }
    std::array<const Section*, 4> sorted;
    for (int i = 0; i < 4; ++i) sorted[i] = &sections_[i];
    std::sort(sorted.begin(), sorted.end(),
              [](const Section* a, const Section* b) { return a->offset < b->offset; });
    for (int i = 0; i + 1 < 4; ++i) {
      const Section& a = *sorted[i];
      const Section& b = *sorted[i + 1];
      if (a.size > 0 && b.size > 0 && a.offset + a.size > b.offset) {
        return Error(b.field,
                     absl::StrCat("section '", b.name, "' at ", b.offset, " overlaps section '",
                                  a.name, "' [", a.offset, ", ", a.offset + a.size, ")"));
      }
    }
    const Section& sequences = sections_[2];
    if (sequences.size != uint64_t{num_sequences_} * pcdb::kSequenceRecordSize) {
      return Error(
          sequences.field + 8,
          absl::StrCat("sequences section size ", sequences.size, " does not match num_sequences ",
                       num_sequences_, " x ", pcdb::kSequenceRecordSize, " bytes"));
    }
    const Section& poses = sections_[3];
    const uint64_t frame_bytes = uint64_t{static_cast<uint32_t>(parsed_.num_dofs)} * 4;
    if (num_frames_ > poses.size / frame_bytes) {
      return Error(pcdb::kOffNumFrames,
                   absl::StrCat("num_frames ", num_frames_, " exceeds the poses section (",
                                poses.size, " bytes hold ", poses.size / frame_bytes, " frames of ",
                                parsed_.num_dofs, " float32 DOFs)"));
    }
    if (num_frames_ * frame_bytes != poses.size) {
      return Error(poses.field + 8,
                   absl::StrCat("poses section size ", poses.size, " is not num_frames ",
                                num_frames_, " x num_dofs ", parsed_.num_dofs, " x 4 bytes"));
    }
    if (num_frames_ > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
      return Error(pcdb::kOffNumFrames, "num_frames is too large");
    }
    parsed_.num_frames = static_cast<int64_t>(num_frames_);
    parsed_.poses_offset = poses.offset;
    return absl::OkStatus();
  }

  // The string at (offset, length) read from the record field at `field`.
  absl::StatusOr<std::string> String(const SectionReader& r, uint64_t field,
                                     absl::string_view what) const {
    const uint32_t offset = r.Field<uint32_t>(field);
    const uint32_t length = r.Field<uint32_t>(field + 4);
    const Section& strings = sections_[0];
    if (uint64_t{offset} + length > strings.size) {
      return Error(r.record() + field,
                   absl::StrCat(what, " [offset ", offset, ", length ", length,
                                "] lies outside the string table (", strings.size, " bytes)"));
    }
    return std::string(reinterpret_cast<const char*>(image_.data() + strings.offset + offset),
                       length);
  }

  absl::Status ReadSkeletons() {
    SectionReader r(image_, sections_[1], source_);
    for (uint32_t k = 0; k < num_skeletons_; ++k) {
      const std::string label = absl::StrCat("skeleton ", k);
      const uint64_t start = r.pos();
      if (absl::Status s = r.Begin(pcdb::kSkeletonRecordSize, label); !s.ok()) return s;
      RawSkeleton raw;
      absl::StatusOr<std::string> name = String(r, 0, absl::StrCat(label, " name"));
      if (!name.ok()) return name.status();
      raw.name = *std::move(name);
      raw.units.length_to_m = r.Field<double>(8);
      const uint32_t num_joints = r.Field<uint32_t>(16);
      const uint32_t num_end_sites = r.Field<uint32_t>(20);
      const uint32_t num_dofs = r.Field<uint32_t>(24);
      const uint8_t degrees = r.Field<uint8_t>(28);
      if (degrees > 1) {
        return Error(r.record() + 28,
                     absl::StrCat(label, ": angles_in_degrees is ", degrees, ", expected 0 or 1"));
      }
      raw.units.angles_in_degrees = degrees == 1;
      if (r.Field<uint8_t>(29) != 0 || r.Field<uint16_t>(30) != 0) {
        return Error(r.record() + 29, absl::StrCat(label, ": padding bytes are not zero"));
      }
      if (!std::isfinite(raw.units.length_to_m) || raw.units.length_to_m <= 0) {
        return Error(r.record() + 8, absl::StrCat(label, ": length unit ", raw.units.length_to_m,
                                                  " is not positive and finite"));
      }
      if (num_dofs != static_cast<uint32_t>(parsed_.num_dofs)) {
        return Error(r.record() + 24, absl::StrCat(label, " has ", num_dofs,
                                                   " DOFs but the header says ", parsed_.num_dofs));
      }
      // Checked before allocating so that a forged count cannot exhaust memory.
      const uint64_t needed = uint64_t{num_joints} * pcdb::kJointRecordSize +
                              uint64_t{num_dofs} * pcdb::kDofRecordSize +
                              uint64_t{num_end_sites} * pcdb::kEndSiteRecordSize;
      if (num_joints == 0 || needed > r.remaining()) {
        return Error(r.record() + 16,
                     absl::StrCat(label, ": ", num_joints, " joints, ", num_dofs, " DOFs and ",
                                  num_end_sites, " end sites need ", needed,
                                  " bytes but the skeletons section has ", r.remaining(), " left",
                                  num_joints == 0 ? " (and a skeleton needs a joint)" : ""));
      }
      raw.joints.resize(num_joints);
      uint64_t dof_sum = 0;
      for (uint32_t j = 0; j < num_joints; ++j) {
        const std::string joint_label = absl::StrCat(label, " joint ", j);
        if (absl::Status s = r.Begin(pcdb::kJointRecordSize, joint_label); !s.ok()) return s;
        RawJoint& joint = raw.joints[j];
        absl::StatusOr<std::string> joint_name = String(r, 0, absl::StrCat(joint_label, " name"));
        if (!joint_name.ok()) return joint_name.status();
        joint.name = *std::move(joint_name);
        joint.parent = r.Field<int32_t>(8);
        const uint8_t order = r.Field<uint8_t>(12);
        const uint8_t joint_dofs = r.Field<uint8_t>(13);
        const uint8_t has_asf = r.Field<uint8_t>(14);
        const uint8_t axis_order = r.Field<uint8_t>(15);
        if (order > 5) {
          return Error(r.record() + 12,
                       absl::StrCat(joint_label, ": rotation order ", order, " is not in 0..5"));
        }
        if (joint_dofs > 6) {
          return Error(r.record() + 13,
                       absl::StrCat(joint_label, ": ", joint_dofs, " DOFs, at most 6 allowed"));
        }
        if (has_asf > 1 || axis_order > 5 || (has_asf == 0 && axis_order != 0)) {
          return Error(r.record() + 14, absl::StrCat(joint_label, ": ASF flag ", has_asf,
                                                     " / axis order ", axis_order, " are invalid"));
        }
        joint.rotation_order = static_cast<EulerOrder>(order);
        joint.dofs.resize(joint_dofs);
        dof_sum += joint_dofs;
        joint.offset_m = r.Vec3(16);
        joint.pre_rotation = Eigen::Quaterniond(r.Field<double>(40), r.Field<double>(48),
                                                r.Field<double>(56), r.Field<double>(64));
        if (has_asf == 1) {
          AsfBone bone;
          bone.id = r.Field<int32_t>(72);
          bone.direction = r.Vec3(80);
          bone.length_m = r.Field<double>(104);
          bone.axis_rad = r.Vec3(112);
          bone.axis_order = static_cast<EulerOrder>(axis_order);
          joint.asf = bone;
        }
        if (r.Field<uint32_t>(76) != 0) {
          return Error(r.record() + 76, absl::StrCat(joint_label, ": padding is not zero"));
        }
      }
      if (dof_sum != num_dofs) {
        return Error(start + 24, absl::StrCat(label, " says ", num_dofs,
                                              " DOFs but its joints have ", dof_sum));
      }
      for (RawJoint& joint : raw.joints) {
        for (RawDof& dof : joint.dofs) {
          if (absl::Status s = r.Begin(pcdb::kDofRecordSize, absl::StrCat(label, " DOF"));
              !s.ok()) {
            return s;
          }
          const uint8_t type = r.Field<uint8_t>(0);
          if (type > 5) {
            return Error(r.record(), absl::StrCat(label, " joint '", joint.name, "': DOF type ",
                                                  type, " is not in 0..5"));
          }
          for (int b = 1; b < 8; ++b) {
            if (r.Field<uint8_t>(b) != 0) {
              return Error(r.record() + b, absl::StrCat(label, ": DOF padding is not zero"));
            }
          }
          dof.type = static_cast<DofType>(type);
          dof.limit_min = r.Field<double>(8);
          dof.limit_max = r.Field<double>(16);
        }
      }
      raw.end_sites.resize(num_end_sites);
      for (uint32_t e = 0; e < num_end_sites; ++e) {
        const std::string site_label = absl::StrCat(label, " end site ", e);
        if (absl::Status s = r.Begin(pcdb::kEndSiteRecordSize, site_label); !s.ok()) return s;
        RawEndSite& site = raw.end_sites[e];
        absl::StatusOr<std::string> site_name = String(r, 0, absl::StrCat(site_label, " name"));
        if (!site_name.ok()) return site_name.status();
        site.name = *std::move(site_name);
        site.parent = r.Field<int32_t>(8);
        if (r.Field<uint32_t>(12) != 0) {
          return Error(r.record() + 12, absl::StrCat(site_label, ": padding is not zero"));
        }
        site.offset_m = r.Vec3(16);
      }
      // The stored order must already be depth-first: the pose layout is defined by it, and
      // BuildSkeleton would silently reorder anything else.
      for (uint32_t j = 0; j < num_joints; ++j) {
        const int parent = raw.joints[j].parent;
        if ((j == 0) != (parent == -1) || parent >= static_cast<int>(j)) {
          return Error(start,
                       absl::StrCat(label, " joint ", j, " '", raw.joints[j].name, "' has parent ",
                                    parent, "; joints must be stored depth-first from the root"));
        }
      }
      absl::StatusOr<Skeleton> skeleton = BuildSkeleton(raw);
      if (!skeleton.ok()) {
        return Error(start, absl::StrCat(label, ": ", skeleton.status().message()));
      }
      for (int j = 0; j < skeleton->num_joints(); ++j) {
        if (skeleton->joint_name(j) != raw.joints[j].name) {
          return Error(start, absl::StrCat(label, ": joint '", raw.joints[j].name,
                                           "' is not in depth-first order"));
        }
      }
      if (!parsed_.skeletons.empty()) {
        std::string difference;
        if (!parsed_.skeletons.front().SameTopology(*skeleton, &difference)) {
          return Error(start,
                       absl::StrCat(label, ": topology differs from skeleton 0: ", difference));
        }
      }
      parsed_.skeletons.push_back(*std::move(skeleton));
    }
    if (r.remaining() != 0) {
      return Error(r.pos(), absl::StrCat(r.remaining(),
                                         " unused bytes at the end of the skeletons section"));
    }
    return absl::OkStatus();
  }

  absl::Status ReadSequences() {
    SectionReader r(image_, sections_[2], source_);
    std::vector<bool> used(num_skeletons_, false);
    uint64_t next_frame = 0;
    parsed_.sequences.reserve(num_sequences_);
    for (uint32_t k = 0; k < num_sequences_; ++k) {
      std::string label = absl::StrCat("sequence ", k);
      if (absl::Status s = r.Begin(pcdb::kSequenceRecordSize, label); !s.ok()) return s;
      SequenceInfo seq;
      absl::StatusOr<std::string> name = String(r, 0, absl::StrCat(label, " name"));
      if (!name.ok()) return name.status();
      seq.name = *std::move(name);
      label = absl::StrCat("sequence ", k, " '", seq.name, "'");
      absl::StatusOr<std::string> text = String(r, 8, absl::StrCat(label, " label"));
      if (!text.ok()) return text.status();
      seq.label = *std::move(text);
      text = String(r, 16, absl::StrCat(label, " subject"));
      if (!text.ok()) return text.status();
      seq.subject = *std::move(text);
      text = String(r, 24, absl::StrCat(label, " source"));
      if (!text.ok()) return text.status();
      seq.source = *std::move(text);
      if (seq.name.empty()) return Error(r.record(), absl::StrCat(label, " has an empty name"));
      const uint32_t skeleton_index = r.Field<uint32_t>(32);
      if (skeleton_index >= num_skeletons_) {
        return Error(r.record() + 32,
                     absl::StrCat(label, ": skeleton index ", skeleton_index, " is out of range (",
                                  num_skeletons_, " skeletons)"));
      }
      used[skeleton_index] = true;
      seq.skeleton_index = static_cast<int>(skeleton_index);
      if (r.Field<uint32_t>(36) != 0) {
        return Error(r.record() + 36, absl::StrCat(label, ": padding is not zero"));
      }
      seq.fps = r.Field<double>(40);
      if (!std::isfinite(seq.fps) || seq.fps <= 0) {
        return Error(r.record() + 40,
                     absl::StrCat(label, ": fps ", seq.fps, " is not positive and finite"));
      }
      const uint64_t first = r.Field<uint64_t>(48);
      const uint64_t count = r.Field<uint64_t>(56);
      if (first != next_frame) {
        return Error(r.record() + 48,
                     absl::StrCat(label, ": first_frame ", first, ", expected ", next_frame,
                                  " (sequences are stored contiguously, in order)"));
      }
      // Motion counts frames in an int.
      if (count == 0 || count > static_cast<uint64_t>(std::numeric_limits<int>::max())) {
        return Error(r.record() + 56,
                     absl::StrCat(label, ": num_frames ", count, " is out of range [1, ",
                                  std::numeric_limits<int>::max(), "]"));
      }
      if (count > num_frames_ - first) {
        return Error(r.record() + 56,
                     absl::StrCat(label, ": frames [", first, ", ", first + count,
                                  ") exceed the database's num_frames ", num_frames_));
      }
      seq.first_frame = static_cast<int64_t>(first);
      seq.num_frames = static_cast<int64_t>(count);
      next_frame = first + count;
      auto [it, inserted] = parsed_.by_name.emplace(seq.name, static_cast<int>(k));
      if (!inserted) {
        return Error(r.record(), absl::StrCat(label, ": the name repeats sequence ", it->second));
      }
      parsed_.sequences.push_back(std::move(seq));
    }
    if (next_frame != num_frames_) {
      return Error(pcdb::kOffNumFrames, absl::StrCat("num_frames ", num_frames_,
                                                     " but the sequences cover ", next_frame));
    }
    for (uint32_t k = 0; k < num_skeletons_; ++k) {
      if (!used[k]) {
        return Error(pcdb::kOffNumSkeletons,
                     absl::StrCat("skeleton ", k, " is used by no sequence"));
      }
    }
    return absl::OkStatus();
  }

  const Image& image_;
  std::string source_;
  Parsed parsed_;
  uint64_t num_frames_ = 0;
  uint32_t num_sequences_ = 0;
  uint32_t num_skeletons_ = 0;
  std::array<Section, 4> sections_;
};

struct FreeDeleter {
  void operator()(unsigned char* p) const { std::free(p); }
};

}  // namespace

// ---------------------------------------------------------------------------------------------

struct MotionDatabase::Storage {
  Storage() = default;
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;
  ~Storage() {
    if (mapping != nullptr) ::munmap(mapping, mapping_size);
  }

  // Exactly one of these holds the bytes (none for an empty file).
  void* mapping = nullptr;
  size_t mapping_size = 0;
  std::string owned;
  std::unique_ptr<unsigned char, FreeDeleter> aligned;

  const unsigned char* data = nullptr;
  size_t size = 0;

  uint32_t version = 0;
  int num_dofs = 0;
  int64_t num_frames = 0;
  const float* poses = nullptr;
  std::unordered_map<std::string, int> by_name;
};

MotionDatabase::MotionDatabase(MotionDatabase&&) noexcept = default;
MotionDatabase& MotionDatabase::operator=(MotionDatabase&&) noexcept = default;
MotionDatabase::~MotionDatabase() = default;

absl::StatusOr<MotionDatabase> MotionDatabase::FromStorage(std::unique_ptr<Storage> storage,
                                                           std::string_view source) {
  static const unsigned char kNothing = 0;
  const Image image(storage->data != nullptr ? storage->data : &kNothing, storage->size);
  absl::StatusOr<Parsed> parsed = Validator(image, source).Run();
  if (!parsed.ok()) return parsed.status();
  storage->version = parsed->version;
  storage->num_dofs = parsed->num_dofs;
  storage->num_frames = parsed->num_frames;
  storage->poses = reinterpret_cast<const float*>(storage->data + parsed->poses_offset);
  storage->by_name = std::move(parsed->by_name);
  MotionDatabase db;
  db.storage_ = std::move(storage);
  db.skeletons_ = std::move(parsed->skeletons);
  db.sequences_ = std::move(parsed->sequences);
  return db;
}

absl::StatusOr<MotionDatabase> MotionDatabase::Open(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    const std::string message = absl::StrCat(path, ": cannot open: ", std::strerror(err));
    return err == ENOENT ? absl::NotFoundError(message) : absl::PermissionDeniedError(message);
  }
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a regular file"));
  }
  auto storage = std::make_unique<Storage>();
  storage->size = static_cast<size_t>(st.st_size);
  if (storage->size > 0) {
    // MAP_POPULATE reads the file in large batches up front; the checksum touches every page
    // anyway, and demand faults one page at a time are several times slower.
    void* mapping = ::mmap(nullptr, storage->size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
    if (mapping == MAP_FAILED) {
      const int err = errno;
      ::close(fd);
      return absl::InternalError(absl::StrCat(path, ": mmap failed: ", std::strerror(err)));
    }
    storage->mapping = mapping;
    storage->mapping_size = storage->size;
    storage->data = static_cast<const unsigned char*>(mapping);
  }
  ::close(fd);
  return FromStorage(std::move(storage), path);
}

absl::StatusOr<MotionDatabase> MotionDatabase::FromBytes(std::string bytes,
                                                         std::string_view source) {
  auto storage = std::make_unique<Storage>();
  storage->owned = std::move(bytes);
  storage->size = storage->owned.size();
  const auto* data = reinterpret_cast<const unsigned char*>(storage->owned.data());
  if (reinterpret_cast<uintptr_t>(data) % pcdb::kPosesAlignment != 0 && storage->size > 0) {
    // The float poses are read in place, so the image needs the alignment the file has on disk.
    const size_t rounded = AlignUp(storage->size, pcdb::kPosesAlignment);
    auto* copy = static_cast<unsigned char*>(std::aligned_alloc(pcdb::kPosesAlignment, rounded));
    if (copy == nullptr) {
      return absl::ResourceExhaustedError(
          absl::StrCat(std::string(source), ": cannot allocate ", rounded, " bytes"));
    }
    std::memcpy(copy, data, storage->size);
    storage->aligned.reset(copy);
    std::string().swap(storage->owned);
    data = copy;
  }
  storage->data = data;
  return FromStorage(std::move(storage), source);
}

uint32_t MotionDatabase::format_version() const { return storage_->version; }
int MotionDatabase::num_dofs() const { return storage_->num_dofs; }
int64_t MotionDatabase::num_frames() const { return storage_->num_frames; }

std::optional<int> MotionDatabase::FindSequence(std::string_view name) const {
  auto it = storage_->by_name.find(std::string(name));
  if (it == storage_->by_name.end()) return std::nullopt;
  return it->second;
}

std::span<const float> MotionDatabase::frame(int64_t global_frame) const {
  assert(global_frame >= 0 && global_frame < storage_->num_frames);
  return {storage_->poses + global_frame * storage_->num_dofs,
          static_cast<size_t>(storage_->num_dofs)};
}

std::span<const float> MotionDatabase::sequence_poses(int s) const {
  const SequenceInfo& seq = sequences_[s];
  return {storage_->poses + seq.first_frame * storage_->num_dofs,
          static_cast<size_t>(seq.num_frames * storage_->num_dofs)};
}

std::span<const float> MotionDatabase::all_poses() const {
  return {storage_->poses, static_cast<size_t>(storage_->num_frames * storage_->num_dofs)};
}

Motion MotionDatabase::ExtractMotion(int s) const {
  Motion motion;
  motion.name = sequences_[s].name;
  motion.skeleton = sequence_skeleton(s);
  motion.fps = sequences_[s].fps;
  const std::span<const float> poses = sequence_poses(s);
  motion.poses.assign(poses.begin(), poses.end());
  return motion;
}

// ---------------------------------------------------------------------------------------------

absl::Status MotionDatabaseBuilder::Add(const Motion& motion, std::string_view label,
                                        std::string_view subject, std::string_view source) {
  const std::string prefix = absl::StrCat("sequence '", motion.name, "': ");
  if (motion.name.empty()) return absl::InvalidArgumentError("sequence '': the name is empty");
  const int num_dofs = motion.num_dofs();
  if (num_dofs == 0 || motion.poses.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(prefix, "the motion has no frames"));
  }
  if (motion.poses.size() % num_dofs != 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        prefix, motion.poses.size(), " pose values are not a multiple of ", num_dofs, " DOFs"));
  }
  if (!std::isfinite(motion.fps) || motion.fps <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(prefix, "fps ", motion.fps, " is not positive and finite"));
  }
  for (const SequenceInfo& seq : sequences_) {
    if (seq.name == motion.name) {
      return absl::InvalidArgumentError(
          absl::StrCat(prefix, "a sequence with this name is already in the database"));
    }
  }
  if (!skeletons_.empty()) {
    std::string difference;
    if (!skeletons_.front().SameTopology(motion.skeleton, &difference)) {
      return absl::InvalidArgumentError(
          absl::StrCat(prefix, "skeleton topology differs from the database's: ", difference));
    }
  }
  constexpr double kFloatMax = std::numeric_limits<float>::max();
  for (size_t i = 0; i < motion.poses.size(); ++i) {
    const double v = motion.poses[i];
    if (!std::isfinite(v) || std::abs(v) > kFloatMax) {
      return absl::InvalidArgumentError(absl::StrCat(prefix, "frame ", i / num_dofs, " DOF '",
                                                     motion.skeleton.dof_names()[i % num_dofs],
                                                     "' is ", v, ", not a finite float32 value"));
    }
  }
  const int64_t frames = static_cast<int64_t>(motion.poses.size() / num_dofs);
  if (frames > std::numeric_limits<int>::max()) {
    return absl::InvalidArgumentError(absl::StrCat(prefix, "too many frames"));
  }

  int skeleton_index = -1;
  for (size_t k = 0; k < skeletons_.size(); ++k) {
    if (IdenticalSkeletons(skeletons_[k], motion.skeleton)) {
      skeleton_index = static_cast<int>(k);
      break;
    }
  }
  if (skeleton_index < 0) {
    skeleton_index = static_cast<int>(skeletons_.size());
    skeletons_.push_back(motion.skeleton);
  }
  SequenceInfo seq;
  seq.name = motion.name;
  seq.label = std::string(label);
  seq.subject = std::string(subject);
  seq.source = std::string(source);
  seq.skeleton_index = skeleton_index;
  seq.fps = motion.fps;
  seq.first_frame = num_frames();
  seq.num_frames = frames;
  sequences_.push_back(std::move(seq));
  poses_.reserve(poses_.size() + motion.poses.size());
  for (double v : motion.poses) poses_.push_back(static_cast<float>(v));
  return absl::OkStatus();
}

absl::Status MotionDatabaseBuilder::AddAll(const MotionDatabase& db) {
  // Checked up front so that a refused database adds nothing.
  if (!skeletons_.empty()) {
    std::string difference;
    if (!skeletons_.front().SameTopology(db.skeleton(), &difference)) {
      return absl::InvalidArgumentError(
          absl::StrCat("sequence '", db.sequence(0).name,
                       "': skeleton topology differs from the database's: ", difference));
    }
  }
  std::unordered_set<std::string> names;
  for (const SequenceInfo& seq : sequences_) names.insert(seq.name);
  for (const SequenceInfo& seq : db.sequences()) {
    if (names.contains(seq.name)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "sequence '", seq.name, "': a sequence with this name is already in the database"));
    }
  }
  for (int s = 0; s < db.num_sequences(); ++s) {
    const SequenceInfo& seq = db.sequence(s);
    if (absl::Status status = Add(db.ExtractMotion(s), seq.label, seq.subject, seq.source);
        !status.ok()) {
      return status;
    }
  }
  return absl::OkStatus();
}

int64_t MotionDatabaseBuilder::num_frames() const {
  if (skeletons_.empty()) return 0;
  return static_cast<int64_t>(poses_.size()) / skeletons_.front().num_dofs();
}

absl::StatusOr<std::string> MotionDatabaseBuilder::Serialize() const {
  if (sequences_.empty()) {
    return absl::FailedPreconditionError("cannot serialize an empty motion database");
  }
  std::string bytes = BuildPrefix(skeletons_, sequences_, poses_);
  const size_t at = bytes.size();
  bytes.resize(at + poses_.size() * sizeof(float));
  if (!poses_.empty()) std::memcpy(bytes.data() + at, poses_.data(), poses_.size() * sizeof(float));
  return bytes;
}

absl::Status MotionDatabaseBuilder::WriteFile(const std::string& path) const {
  if (sequences_.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat(path, ": cannot write an empty motion database"));
  }
  // Streams the poses from memory instead of building one more copy of the whole file.
  return WriteAtomically(path, BuildPrefix(skeletons_, sequences_, poses_), poses_);
}

}  // namespace posecast
