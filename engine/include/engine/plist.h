#pragma once
// Apple XML property lists (the format of InVesalius project metadata): a small, strict parser.
#include <map>
#include <memory>
#include <string>
#include <variant>
#include <vector>

namespace og {

struct PlistValue;
using PlistArray = std::vector<PlistValue>;
using PlistDict = std::map<std::string, PlistValue>;

/// One plist value: string, integer, real, boolean, array or dict (<data> and <date> read as strings).
struct PlistValue {
  std::variant<std::string, long long, double, bool, PlistArray, PlistDict> v;

  bool is_dict() const { return std::holds_alternative<PlistDict>(v); }
  bool is_array() const { return std::holds_alternative<PlistArray>(v); }
  bool is_string() const { return std::holds_alternative<std::string>(v); }
  bool is_number() const { return std::holds_alternative<long long>(v) || std::holds_alternative<double>(v); }
  /// The entry `key` of a dict, or nullptr when this is not a dict or has no such key.
  const PlistValue* find(const std::string& key) const;
  /// Integer or real as double (throws std::invalid_argument when not a number).
  double number() const;
};

/// Parses an XML plist document. Throws std::invalid_argument describing the first problem (with
/// its byte offset) on malformed input. Nesting deeper than 64 levels is rejected.
PlistValue parse_xml_plist(const std::string& text);

}  // namespace og
