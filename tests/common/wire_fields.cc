#include "tests/common/wire_fields.h"

#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/text_format.h>
#include <google/protobuf/util/message_differencer.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

namespace posecast::wire_fields {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::EnumDescriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::FileDescriptor;
using google::protobuf::Reflection;

// A leaf field and the message fields leading to it from a converter's message.
using Path = std::vector<const FieldDescriptor*>;

bool IsMessage(const FieldDescriptor* f) {
  return f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE;
}

// Every leaf below `d`: scalars, and message fields of a message type with no fields (or one
// already on the way, so that a recursive message ends).
void CollectLeaves(const Descriptor* d, std::vector<const Descriptor*>* on_path, Path* prefix,
                   std::vector<Path>* out) {
  on_path->push_back(d);
  for (int i = 0; i < d->field_count(); ++i) {
    const FieldDescriptor* f = d->field(i);
    prefix->push_back(f);
    const Descriptor* type = IsMessage(f) ? f->message_type() : nullptr;
    if (type != nullptr && type->field_count() > 0 &&
        std::find(on_path->begin(), on_path->end(), type) == on_path->end()) {
      CollectLeaves(type, on_path, prefix, out);
    } else {
      out->push_back(*prefix);
    }
    prefix->pop_back();
  }
  on_path->pop_back();
}

std::vector<Path> Leaves(const Descriptor* d) {
  std::vector<const Descriptor*> on_path;
  Path prefix;
  std::vector<Path> out;
  CollectLeaves(d, &on_path, &prefix, &out);
  return out;
}

// "posecast.v1.PoseFrame.status.solver.iterations".
std::string PathName(const Descriptor* root, const Path& path, size_t length) {
  std::string name = root->full_name();
  for (size_t i = 0; i < length; ++i) name += "." + path[i]->name();
  return name;
}

void AddDefault(Message* m, const FieldDescriptor* f) {
  const Reflection* r = m->GetReflection();
  switch (f->cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32:
      return r->AddInt32(m, f, 0);
    case FieldDescriptor::CPPTYPE_INT64:
      return r->AddInt64(m, f, 0);
    case FieldDescriptor::CPPTYPE_UINT32:
      return r->AddUInt32(m, f, 0);
    case FieldDescriptor::CPPTYPE_UINT64:
      return r->AddUInt64(m, f, 0);
    case FieldDescriptor::CPPTYPE_DOUBLE:
      return r->AddDouble(m, f, 0.0);
    case FieldDescriptor::CPPTYPE_FLOAT:
      return r->AddFloat(m, f, 0.0f);
    case FieldDescriptor::CPPTYPE_BOOL:
      return r->AddBool(m, f, false);
    case FieldDescriptor::CPPTYPE_ENUM:
      return r->AddEnumValue(m, f, f->enum_type()->value(0)->number());
    case FieldDescriptor::CPPTYPE_STRING:
      return r->AddString(m, f, "");
    case FieldDescriptor::CPPTYPE_MESSAGE:
      r->AddMessage(m, f);
      return;
  }
}

// Sets every message field and gives every empty repeated field one element, all the way down.
void Complete(Message* m, std::vector<const Descriptor*>* on_path) {
  const Descriptor* d = m->GetDescriptor();
  if (std::find(on_path->begin(), on_path->end(), d) != on_path->end()) return;
  on_path->push_back(d);
  const Reflection* r = m->GetReflection();
  for (int i = 0; i < d->field_count(); ++i) {
    const FieldDescriptor* f = d->field(i);
    if (f->is_repeated()) {
      if (r->FieldSize(*m, f) == 0) AddDefault(m, f);
      if (IsMessage(f)) {
        for (int e = 0; e < r->FieldSize(*m, f); ++e) {
          Complete(r->MutableRepeatedMessage(m, f, e), on_path);
        }
      }
    } else if (IsMessage(f)) {
      Complete(r->MutableMessage(m, f), on_path);
    }
  }
  on_path->pop_back();
}

template <typename T>
T Other(T v) {
  if constexpr (std::is_floating_point_v<T>) {
    return std::isfinite(v) ? v + T(0.5) : T(0.5);
  } else {
    return v == std::numeric_limits<T>::max() ? v - 1 : v + 1;
  }
}

// Another value of the enum than `number`: the next one declared.
bool OtherEnum(const EnumDescriptor* e, int number, int* out) {
  if (e->value_count() < 2) return false;
  int index = 0;
  for (int i = 0; i < e->value_count(); ++i) {
    if (e->value(i)->number() == number) index = i;
  }
  for (int step = 1; step < e->value_count(); ++step) {
    const int candidate = e->value((index + step) % e->value_count())->number();
    if (candidate != number) {
      *out = candidate;
      return true;
    }
  }
  return false;
}

// Changes the leaf at `path` (the first element of every repeated field on the way, which
// Complete() made sure exists). False, with *why, when it cannot.
bool Change(Message* m, const Path& path, std::string* why) {
  for (size_t i = 0; i + 1 < path.size(); ++i) {
    const Reflection* r = m->GetReflection();
    m = path[i]->is_repeated() ? r->MutableRepeatedMessage(m, path[i], 0)
                               : r->MutableMessage(m, path[i]);
  }
  const FieldDescriptor* f = path.back();
  const Reflection* r = m->GetReflection();
  if (f->is_repeated()) {
    switch (f->cpp_type()) {
      case FieldDescriptor::CPPTYPE_INT32:
        r->SetRepeatedInt32(m, f, 0, Other(r->GetRepeatedInt32(*m, f, 0)));
        return true;
      case FieldDescriptor::CPPTYPE_INT64:
        r->SetRepeatedInt64(m, f, 0, Other(r->GetRepeatedInt64(*m, f, 0)));
        return true;
      case FieldDescriptor::CPPTYPE_UINT32:
        r->SetRepeatedUInt32(m, f, 0, Other(r->GetRepeatedUInt32(*m, f, 0)));
        return true;
      case FieldDescriptor::CPPTYPE_UINT64:
        r->SetRepeatedUInt64(m, f, 0, Other(r->GetRepeatedUInt64(*m, f, 0)));
        return true;
      case FieldDescriptor::CPPTYPE_DOUBLE:
        r->SetRepeatedDouble(m, f, 0, Other(r->GetRepeatedDouble(*m, f, 0)));
        return true;
      case FieldDescriptor::CPPTYPE_FLOAT:
        r->SetRepeatedFloat(m, f, 0, Other(r->GetRepeatedFloat(*m, f, 0)));
        return true;
      case FieldDescriptor::CPPTYPE_BOOL:
        r->SetRepeatedBool(m, f, 0, !r->GetRepeatedBool(*m, f, 0));
        return true;
      case FieldDescriptor::CPPTYPE_ENUM: {
        int other = 0;
        if (!OtherEnum(f->enum_type(), r->GetRepeatedEnumValue(*m, f, 0), &other)) break;
        r->SetRepeatedEnumValue(m, f, 0, other);
        return true;
      }
      case FieldDescriptor::CPPTYPE_STRING:
        r->SetRepeatedString(m, f, 0, r->GetRepeatedString(*m, f, 0) + "x");
        return true;
      case FieldDescriptor::CPPTYPE_MESSAGE:  // a message with no fields: one element more
        r->AddMessage(m, f);
        return true;
    }
  } else {
    switch (f->cpp_type()) {
      case FieldDescriptor::CPPTYPE_INT32:
        r->SetInt32(m, f, Other(r->GetInt32(*m, f)));
        return true;
      case FieldDescriptor::CPPTYPE_INT64:
        r->SetInt64(m, f, Other(r->GetInt64(*m, f)));
        return true;
      case FieldDescriptor::CPPTYPE_UINT32:
        r->SetUInt32(m, f, Other(r->GetUInt32(*m, f)));
        return true;
      case FieldDescriptor::CPPTYPE_UINT64:
        r->SetUInt64(m, f, Other(r->GetUInt64(*m, f)));
        return true;
      case FieldDescriptor::CPPTYPE_DOUBLE:
        r->SetDouble(m, f, Other(r->GetDouble(*m, f)));
        return true;
      case FieldDescriptor::CPPTYPE_FLOAT:
        r->SetFloat(m, f, Other(r->GetFloat(*m, f)));
        return true;
      case FieldDescriptor::CPPTYPE_BOOL:
        r->SetBool(m, f, !r->GetBool(*m, f));
        return true;
      case FieldDescriptor::CPPTYPE_ENUM: {
        int other = 0;
        if (!OtherEnum(f->enum_type(), r->GetEnumValue(*m, f), &other)) break;
        r->SetEnumValue(m, f, other);
        return true;
      }
      case FieldDescriptor::CPPTYPE_STRING:
        r->SetString(m, f, r->GetString(*m, f) + "x");
        return true;
      case FieldDescriptor::CPPTYPE_MESSAGE:  // a message with no fields: present or not
        if (r->HasField(*m, f)) {
          r->ClearField(m, f);
        } else {
          r->MutableMessage(m, f);
        }
        return true;
    }
  }
  *why = "its enum has a single value";
  return false;
}

// Every value at `path` in `m`, over every element of the repeated fields on the way, with the
// element counts: two messages differ at a leaf when these differ.
void ValuesAt(const Message& m, const Path& path, size_t i, std::vector<std::string>* out) {
  const FieldDescriptor* f = path[i];
  const Reflection* r = m.GetReflection();
  const bool last = i + 1 == path.size();
  if (f->is_repeated()) {
    const int n = r->FieldSize(m, f);
    out->push_back("#" + std::to_string(n));
    for (int e = 0; e < n; ++e) {
      if (!last) {
        ValuesAt(r->GetRepeatedMessage(m, f, e), path, i + 1, out);
      } else if (!IsMessage(f)) {
        std::string value;
        google::protobuf::TextFormat::PrintFieldValueToString(m, f, e, &value);
        out->push_back(std::move(value));
      }
    }
  } else if (!last) {
    ValuesAt(r->GetMessage(m, f), path, i + 1, out);
  } else if (IsMessage(f)) {
    out->push_back(r->HasField(m, f) ? "set" : "unset");
  } else {
    std::string value;
    google::protobuf::TextFormat::PrintFieldValueToString(m, f, -1, &value);
    out->push_back(std::move(value));
  }
}

std::vector<std::string> ValuesAt(const Message& m, const Path& path) {
  std::vector<std::string> out;
  ValuesAt(m, path, 0, &out);
  return out;
}

// Whether some element on the way to the leaf at `path` (from field i) sets it: a non-default
// value, an element of a repeated field, a present message.
bool SetAt(const Message& m, const Path& path, size_t i) {
  const FieldDescriptor* f = path[i];
  const Reflection* r = m.GetReflection();
  const bool last = i + 1 == path.size();
  if (f->is_repeated()) {
    const int n = r->FieldSize(m, f);
    if (last) return n > 0;
    for (int e = 0; e < n; ++e) {
      if (SetAt(r->GetRepeatedMessage(m, f, e), path, i + 1)) return true;
    }
    return false;
  }
  if (!r->HasField(m, f)) return false;
  return last || SetAt(r->GetMessage(m, f), path, i + 1);
}

void CollectMessages(const Descriptor* d, std::vector<const Descriptor*>* out) {
  if (d->options().map_entry()) return;  // walked as its map field
  out->push_back(d);
  for (int i = 0; i < d->nested_type_count(); ++i) CollectMessages(d->nested_type(i), out);
}

// Whether `key` names a field or a path of fields from a message of `file`.
bool NamesAPath(const FileDescriptor& file, const std::string& key) {
  for (int i = 0; i < file.message_type_count(); ++i) {
    std::vector<const Descriptor*> messages;
    CollectMessages(file.message_type(i), &messages);
    for (const Descriptor* d : messages) {
      const std::string prefix = d->full_name() + ".";
      if (key.rfind(prefix, 0) != 0) continue;
      const Descriptor* at = d;
      size_t start = prefix.size();
      bool ok = true;
      while (ok && start <= key.size()) {
        const size_t end = std::min(key.find('.', start), key.size());
        const FieldDescriptor* f =
            at == nullptr ? nullptr : at->FindFieldByName(key.substr(start, end - start));
        ok = f != nullptr;
        if (ok) at = IsMessage(f) ? f->message_type() : nullptr;
        start = end + 1;
      }
      if (ok) return true;
    }
  }
  return false;
}

class Checker {
 public:
  Checker(const FileDescriptor& file, const WireSide& side) : file_(file), side_(side) {}

  CheckResult Run() {
    for (const auto& [key, reason] : side_.unconverted()) {
      if (!NamesAPath(file_, key)) {
        Problem(key + ": listed as unconverted, but names no field or path of " + file_.name());
      }
    }
    for (const WireSide::FromProtoEntry& entry : side_.from_proto()) CheckFromProto(entry);
    for (const WireSide::ToProtoEntry& entry : side_.to_proto()) CheckToProto(entry);
    CheckEveryMessage();
    for (const auto& [key, reason] : side_.unconverted()) {
      if (!used_.contains(key) && NamesAPath(file_, key)) {
        Problem(key +
                ": listed as unconverted, but covers nothing (no converter reaches it): "
                "remove the listing");
      }
    }
    return std::move(result_);
  }

 private:
  void Problem(std::string what) { result_.problems.push_back(side_.name() + ": " + what); }

  // The listing covering `path` from `root`, or nullptr.
  const std::pair<const std::string, std::string>* Listing(const Descriptor* root,
                                                           const Path& path) {
    const auto& listed = side_.unconverted();
    for (size_t i = 0; i < path.size(); ++i) {
      for (const std::string& key : {path[i]->full_name(), PathName(root, path, i + 1)}) {
        auto it = listed.find(key);
        if (it != listed.end()) return &*it;
      }
    }
    return nullptr;
  }

  void Verdict(const Descriptor* root, const Path& path, bool converted,
               const std::string& converter) {
    for (const FieldDescriptor* f : path) visited_.insert(f);
    const std::string name = PathName(root, path, path.size());
    if (const auto* listing = Listing(root, path)) {
      used_.insert(listing->first);
      if (converted) {
        Problem(name + ": listed as unconverted (" + listing->first + ": " + listing->second +
                "), but " + converter + " converts it: remove the listing");
      } else {
        ++result_.listed;
      }
    } else if (converted) {
      ++result_.converted;
    } else {
      Problem(name + ": not converted (" + converter +
              " gives the same value when it changes): convert it, or list it as unconverted "
              "with the reason");
    }
  }

  void CheckFromProto(const WireSide::FromProtoEntry& entry) {
    const Descriptor* root = entry.sample->GetDescriptor();
    const std::string converter = "FromProto(" + root->full_name() + ")";
    std::unique_ptr<Message> base(entry.sample->New());
    base->CopyFrom(*entry.sample);
    std::vector<const Descriptor*> on_path;
    Complete(base.get(), &on_path);
    absl::StatusOr<SameConversion> same = entry.convert_sample(*base);
    if (!same.ok()) {
      Problem(converter + ": the sample (completed: " + base->ShortDebugString() +
              ") does not convert: " + same.status().ToString());
      return;
    }
    for (const Path& path : Leaves(root)) {
      std::unique_ptr<Message> changed(base->New());
      changed->CopyFrom(*base);
      std::string why;
      if (!Change(changed.get(), path, &why)) {
        Problem(PathName(root, path, path.size()) + ": cannot be changed (" + why + ")");
        continue;
      }
      Verdict(root, path, !(*same)(*changed), converter);
    }
  }

  void CheckToProto(const WireSide::ToProtoEntry& entry) {
    const Descriptor* root = entry.sample->GetDescriptor();
    const std::string converter = "ToProto(" + root->full_name() + ")";
    if (entry.filled) {
      for (const Path& path : Leaves(root)) {
        bool converted = SetAt(*entry.sample, path, 0);
        for (const auto& message : entry.more) {
          converted = converted || SetAt(*message, path, 0);
        }
        Verdict(root, path, converted, converter + " (no input's message sets it)");
      }
      return;
    }
    for (const Path& path : Leaves(root)) {
      const std::vector<std::string> base = ValuesAt(*entry.sample, path);
      bool converted = false;
      for (const auto& [name, message] : entry.variants) {
        converted = converted || ValuesAt(*message, path) != base;
      }
      Verdict(root, path, converted, converter + " (no variant changes it)");
    }
  }

  // Messages no converter reached, and fields no converter reached in messages one did.
  void CheckEveryMessage() {
    std::vector<const Descriptor*> messages;
    for (int i = 0; i < file_.message_type_count(); ++i) {
      CollectMessages(file_.message_type(i), &messages);
    }
    std::set<std::string> names;
    for (const Descriptor* d : messages) {
      names.insert(d->full_name());
      std::vector<std::string> missing;
      bool reached = false;
      for (int i = 0; i < d->field_count(); ++i) {
        const FieldDescriptor* f = d->field(i);
        if (visited_.contains(f)) {
          reached = true;
          continue;
        }
        if (side_.unconverted().contains(f->full_name())) {
          used_.insert(f->full_name());
          continue;
        }
        missing.push_back(f->name());
      }
      auto unused = side_.unused().find(d->full_name());
      if (unused != side_.unused().end()) {
        if (reached) {
          Problem(d->full_name() + ": listed as unused (" + unused->second +
                  "), but a converter reaches it: remove the listing");
        }
        continue;
      }
      if (missing.empty()) continue;
      if (!reached && static_cast<int>(missing.size()) == d->field_count()) {
        std::string fields;
        for (const std::string& m : missing) fields += (fields.empty() ? "" : ", ") + m;
        Problem(d->full_name() + ": no converter reaches it and it is not listed (fields " +
                fields + "): register its converter, or list it as unused with the reason");
      } else {
        for (const std::string& m : missing) {
          Problem(d->full_name() + "." + m +
                  ": no converter reaches it and it is not listed as unconverted");
        }
      }
    }
    for (const auto& [message, reason] : side_.unused()) {
      if (!names.contains(message)) {
        Problem(message + ": listed as unused, but is no message of " + file_.name());
      }
    }
  }

  const FileDescriptor& file_;
  const WireSide& side_;
  CheckResult result_;
  std::set<const FieldDescriptor*> visited_;
  std::set<std::string> used_;  // listings that covered something
};

}  // namespace

WireSide& WireSide::Unconverted(std::string field, std::string reason) {
  unconverted_[std::move(field)] = std::move(reason);
  return *this;
}

WireSide& WireSide::Unused(std::string message, std::string reason) {
  unused_[std::move(message)] = std::move(reason);
  return *this;
}

bool SameMessage(const Message& a, const Message& b) {
  return google::protobuf::util::MessageDifferencer::Equals(a, b);
}

CheckResult Check(const FileDescriptor& file, const WireSide& side) {
  return Checker(file, side).Run();
}

}  // namespace posecast::wire_fields
