// Does one side of the wire (the client SDK, the server) convert every field of every message of
// a proto file? A side registers its converters and the fields it leaves unconverted on purpose,
// each with the reason; Check() walks the file's descriptors by reflection and reports every
// field that is neither.
//
// How a field counts as converted:
// * FromProto (message → value): the sample message is completed (every message field set, every
//   empty repeated field given one element); for each leaf field reachable from it — through
//   message fields and the first element of repeated ones — a copy with that field changed
//   (numbers +1 or +0.5, a bool flipped, "x" appended, the next enum value) is converted, and the
//   field is converted when the value differs (==) from the sample's, or when its conversion
//   fails where the sample's did not (the converter checks the field).
// * ToProto (value → message): named variants of a sample input each change one thing; a leaf
//   field is converted when some variant's message differs from the sample's there.
// * ToProto, filled (value → message, ToProtoFills): for converters whose inputs are too rich to
//   vary one member at a time (a skeleton, a calibration result), inputs whose every member is
//   set; a leaf field is converted when some input's message sets it there (a non-default value;
//   repeated: an element). Weaker than variants (a constant counts), as strong as "every member
//   set → every field written".
// A field is deliberately unconverted when listed by its full name ("posecast.v1.PoseStatus.
// neighbours": wherever its message appears) or by its path from a converter's message
// ("posecast.v1.SkeletonInfo.calibration.calibrated": only there); a listed message field covers
// the fields below it. A message the side never converts is listed whole (Unused).
//
// Check() reports: a field neither converted nor listed; a field listed but converted after all;
// a listing that names nothing or covers nothing; a message no converter reaches that is not
// listed; a sample that does not convert. Registering a side (e.g. the server's, in its test):
//
//   wire_fields::WireSide side("server");
//   side.FromProto(SampleSensorFrame(), [](const v1::SensorFrame& m) { return ...; })
//       .ToProto(TakeInfo{...}, {{"frames", [](TakeInfo* t) { t->frames = 7; }}, ...},
//                [](const TakeInfo& t, v1::TakeInfo* out) { ToProto(t, out); })
//       .Unconverted("posecast.v1.Message.field", "why this side leaves it out")
//       .Unused("posecast.v1.Message", "why this side never converts it");
//   EXPECT_THAT(wire_fields::Check(*v1::TakeInfo::descriptor()->file(), side).problems, IsEmpty());
//
// The values FromProto converts to need == (or are messages); the messages are the generated
// C++ classes.
#ifndef POSECAST_TESTS_COMMON_WIRE_FIELDS_H_
#define POSECAST_TESTS_COMMON_WIRE_FIELDS_H_

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"

namespace posecast::wire_fields {

using google::protobuf::Message;

// Whether a message converts to the same value as the one it was made from.
using SameConversion = std::function<bool(const Message&)>;

template <typename In>
using Variants = std::vector<std::pair<std::string, std::function<void(In*)>>>;

class WireSide {
 public:
  explicit WireSide(std::string name) : name_(std::move(name)) {}

  // `convert(const M&)` returns a value with ==, or an absl::StatusOr of one. The value may be a
  // message too (compared field by field), for a round trip ToProto(FromProto(m)) on a side
  // that has both.
  template <typename M, typename Convert>
  WireSide& FromProto(M sample, Convert convert);

  // `convert(const In&, M*)` fills the message from the input.
  template <typename In, typename M = void, typename Convert>
  WireSide& ToProto(In sample, const Variants<In>& variants, Convert convert);

  // `convert(const In&, M*)` fills the message from each input (at least one).
  template <typename In, typename M = void, typename Convert>
  WireSide& ToProtoFills(std::vector<In> inputs, Convert convert);

  WireSide& Unconverted(std::string field, std::string reason);
  WireSide& Unused(std::string message, std::string reason);

  // For Check().
  struct FromProtoEntry {
    std::unique_ptr<Message> sample;
    // Converts the (completed) sample; fails when it does not convert.
    std::function<absl::StatusOr<SameConversion>(const Message&)> convert_sample;
  };
  struct ToProtoEntry {
    std::unique_ptr<Message> sample;  // the converted sample input
    std::vector<std::pair<std::string, std::unique_ptr<Message>>> variants;  // converted
    // ToProtoFills: the other inputs' messages (the first is `sample`); variants are empty.
    bool filled = false;
    std::vector<std::unique_ptr<Message>> more;
  };
  const std::string& name() const { return name_; }
  const std::vector<FromProtoEntry>& from_proto() const { return from_proto_; }
  const std::vector<ToProtoEntry>& to_proto() const { return to_proto_; }
  const std::map<std::string, std::string>& unconverted() const { return unconverted_; }
  const std::map<std::string, std::string>& unused() const { return unused_; }

 private:
  template <typename T>
  struct IsStatusOr : std::false_type {};
  template <typename T>
  struct IsStatusOr<absl::StatusOr<T>> : std::true_type {};

  template <typename Convert, typename M>
  struct ToProtoMessage;

  std::string name_;
  std::vector<FromProtoEntry> from_proto_;
  std::vector<ToProtoEntry> to_proto_;
  std::map<std::string, std::string> unconverted_;  // field or path → reason
  std::map<std::string, std::string> unused_;       // message → reason
};

struct CheckResult {
  std::vector<std::string> problems;  // one sentence each, naming the field; empty: all good
  int converted = 0;                  // leaf fields (per converter path) that convert
  int listed = 0;                     // leaf fields (per path) listed as unconverted
};

CheckResult Check(const google::protobuf::FileDescriptor& file, const WireSide& side);

// Messages compare by their fields (MessageDifferencer), anything else by ==.
bool SameMessage(const Message& a, const Message& b);
template <typename T>
bool SameValue(const T& a, const T& b) {
  if constexpr (std::is_base_of_v<Message, T>) {
    return SameMessage(a, b);
  } else {
    return a == b;
  }
}

// ---- implementation of the templates ----------------------------------------------------------

template <typename M, typename Convert>
WireSide& WireSide::FromProto(M sample, Convert convert) {
  static_assert(std::is_base_of_v<Message, M>, "FromProto: M is a generated message class");
  FromProtoEntry entry;
  entry.sample = std::make_unique<M>(std::move(sample));
  entry.convert_sample = [convert](const Message& base) -> absl::StatusOr<SameConversion> {
    auto want = convert(static_cast<const M&>(base));
    if constexpr (IsStatusOr<decltype(want)>::value) {
      if (!want.ok()) return want.status();
      return SameConversion([convert, want = *std::move(want)](const Message& m) {
        auto got = convert(static_cast<const M&>(m));
        return got.ok() && SameValue(*got, want);
      });
    } else {
      return SameConversion([convert, want = std::move(want)](const Message& m) {
        return SameValue(convert(static_cast<const M&>(m)), want);
      });
    }
  };
  from_proto_.push_back(std::move(entry));
  return *this;
}

// The message type of `convert(const In&, M*)` when M is not given: the pointee of its second
// parameter, read from a lambda's call operator.
template <typename Convert, typename M>
struct WireSide::ToProtoMessage {
  using type = M;
};
template <typename Convert>
struct WireSide::ToProtoMessage<Convert, void> {
  template <typename C, typename R, typename A, typename B>
  static B Pointee(R (C::*)(A, B*) const);
  using type = decltype(Pointee(&Convert::operator()));
};

template <typename In, typename M, typename Convert>
WireSide& WireSide::ToProto(In sample, const Variants<In>& variants, Convert convert) {
  using Out = typename ToProtoMessage<Convert, M>::type;
  static_assert(std::is_base_of_v<Message, Out>,
                "ToProto: convert(const In&, M*) with M a message");
  ToProtoEntry entry;
  auto base = std::make_unique<Out>();
  convert(sample, base.get());
  entry.sample = std::move(base);
  for (const auto& [name, change] : variants) {
    In input = sample;
    change(&input);
    auto out = std::make_unique<Out>();
    convert(input, out.get());
    entry.variants.emplace_back(name, std::move(out));
  }
  to_proto_.push_back(std::move(entry));
  return *this;
}

template <typename In, typename M, typename Convert>
WireSide& WireSide::ToProtoFills(std::vector<In> inputs, Convert convert) {
  using Out = typename ToProtoMessage<Convert, M>::type;
  static_assert(std::is_base_of_v<Message, Out>,
                "ToProtoFills: convert(const In&, M*) with M a message");
  ToProtoEntry entry;
  entry.filled = true;
  for (const In& input : inputs) {
    auto out = std::make_unique<Out>();
    convert(input, out.get());
    if (entry.sample == nullptr) {
      entry.sample = std::move(out);
    } else {
      entry.more.push_back(std::move(out));
    }
  }
  if (entry.sample == nullptr) entry.sample = std::make_unique<Out>();  // Check() reports it
  to_proto_.push_back(std::move(entry));
  return *this;
}

}  // namespace posecast::wire_fields

#endif  // POSECAST_TESTS_COMMON_WIRE_FIELDS_H_
