#include "libavd/core/options.h"

#include <cmath>
#include <sstream>

#include "libavd/core/error.h"
#include "libavd/core/json.h"

namespace avd::options {
using nlohmann::json;

namespace {
// An integral bound prints as an integer ("minimum": 0, not 0.0), as a reader writes it.
json Bound(const json& v) {
  if (v.is_number_float()) {
    const double x = v.get<double>();
    if (std::abs(x) < 9e15 && x == std::floor(x)) return static_cast<int64_t>(x);
  }
  return v;
}

// A value as a message shows it: strings quoted ('woood'), numbers and the rest as JSON.
std::string Show(const json& v) {
  return v.is_string() ? StrCat("'", v.get<std::string>(), "'") : v.dump();
}

std::string RangeText(const json& s) {
  const bool open = s.contains("exclusiveMinimum");
  const json& lo = open ? s["exclusiveMinimum"] : s["minimum"];
  return StrCat(open ? "(" : "[", Show(lo), ", ", Show(s["maximum"]), "]");
}

void Fail(const std::string& component, const std::string& key, const std::string& what) {
  throw Error(component, StrCat(Dotted(key), " ", what), ErrorKind::kUsage);
}

// Exact for every int64 and uint64 too (seeds beyond a double's 53 bits): x86-64's long double
// has a 64-bit mantissa.
long double Exact(const json& v) {
  if (v.is_number_unsigned()) return static_cast<long double>(v.get<uint64_t>());
  if (v.is_number_integer()) return static_cast<long double>(v.get<int64_t>());
  return v.get<double>();
}

void CheckNumber(const json& v, const json& s, const std::string& key, const std::string& comp) {
  const bool whole = s["type"] == "integer";
  if (!v.is_number() || (whole && !v.is_number_integer()))
    Fail(comp, key, StrCat("must be ", whole ? "a whole number" : "a number", ", not ", Show(v)));
  // NaN fails both comparisons, so it is refused as out of range.
  const long double x = Exact(v);
  const bool open = s.contains("exclusiveMinimum");
  const long double lo = Exact(open ? s["exclusiveMinimum"] : s["minimum"]);
  if (!((open ? x > lo : x >= lo) && x <= Exact(s["maximum"])))
    Fail(comp, key, StrCat("must lie in ", RangeText(s), ", not ", Show(v)));
}
}  // namespace

std::string Dotted(const std::string& key) {
  std::string d = key;
  for (char& c : d)
    if (c == '/') c = '.';
  return d;
}

json NumberSchema(const Range& r, bool whole) {
  json s = {{"type", whole ? "integer" : "number"}};
  s[r.lo_open ? "exclusiveMinimum" : "minimum"] = Bound(r.lo);
  s["maximum"] = Bound(r.hi);
  return s;
}

json ArraySchema(const json& item, int min_items, int max_items) {
  json s = {{"type", "array"}, {"items", item}, {"minItems", min_items}};
  if (max_items > 0) s["maxItems"] = max_items;
  return s;
}

void CheckValue(const json& v, const json& s, const std::string& key, const std::string& comp) {
  if (s.contains("enum")) {
    for (const json& name : s["enum"])
      if (name == v) return;
    std::ostringstream names;
    for (const json& name : s["enum"])
      names << (names.tellp() > 0 ? ", " : "")
            << (name.is_string() ? name.get<std::string>() : name.dump());
    Fail(comp, key, StrCat("must be one of ", names.str(), ", not ", Show(v)));
  }
  const std::string type = s.value("type", "");
  if (type == "boolean") {
    if (!v.is_boolean()) Fail(comp, key, StrCat("must be true or false, not ", Show(v)));
  } else if (type == "number" || type == "integer") {
    CheckNumber(v, s, key, comp);
  } else if (type == "array") {
    if (!v.is_array()) Fail(comp, key, "must be a list");
    const size_t n = v.size();
    if (n < s.value("minItems", size_t{0}) || n > s.value("maxItems", n))
      Fail(comp, key,
           StrCat("must hold ", s.value("minItems", 0),
                  s.contains("maxItems") ? StrCat(" to ", s["maxItems"].get<int>()) : " or more",
                  " items, not ", n));
    for (size_t i = 0; i < n; ++i) CheckValue(v[i], s["items"], StrCat(key, "/", i), comp);
  }
}

void ValidateConfig(const json& config, const json& schema, const std::string& what) {
  avd::json::Validate(config, schema, what, ErrorKind::kUsage);
}

json ConfigSchema(const std::string& title, const std::string& id,
                  const std::vector<std::pair<FieldInfo, json>>& leaves) {
  auto object = [] { return json{{"type", "object"}, {"additionalProperties", false}}; };
  json doc = {
      {"$schema", "http://json-schema.org/draft-07/schema#"}, {"$id", id}, {"title", title}};
  doc.update(object());
  for (const auto& [info, dflt] : leaves) {
    json* at = &doc;
    std::string rest = info.key;
    for (size_t slash; (slash = rest.find('/')) != std::string::npos;) {
      json& child = (*at)["properties"][rest.substr(0, slash)];
      if (child.is_null()) child = object();
      at = &child;
      rest = rest.substr(slash + 1);
    }
    json leaf = info.schema;
    if (!info.doc.empty()) leaf["description"] = info.doc;
    leaf["default"] = dflt;
    (*at)["properties"][rest] = std::move(leaf);
  }
  return doc;
}

}  // namespace avd::options
