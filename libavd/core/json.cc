#include "libavd/core/json.h"

#include <algorithm>
#include <map>
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

#include "libavd/core/embedded_schemas.h"
#include "libavd/core/error.h"
#include "libavd/core/paths.h"

namespace avd::json {

namespace {
constexpr const char* kComponent = "core.json";

// Follows a local "$ref" ("#/definitions/x", "#/$defs/x") inside `root`.
const Json* Deref(const Json& root, const Json* node) {
  for (int hops = 0; node != nullptr && node->is_object() && node->contains("$ref") && hops < 16;
       ++hops) {
    const std::string ref = (*node)["$ref"].get<std::string>();
    if (ref.rfind('#', 0) != 0) return node;
    try {
      node = &root.at(Json::json_pointer(ref.substr(1)));
    } catch (const Json::exception&) {
      return nullptr;
    }
  }
  return node;
}

// The subschema that applies at `segments` of the document (best effort: properties,
// additionalProperties, items, local $ref; combinators are not followed).
const Json* SubschemaAt(const Json& schema, const std::vector<std::string>& segments) {
  const Json* node = Deref(schema, &schema);
  for (const std::string& seg : segments) {
    if (node == nullptr || !node->is_object()) return nullptr;
    const Json* next = nullptr;
    if (node->contains("properties") && (*node)["properties"].contains(seg)) {
      next = &(*node)["properties"][seg];
    } else if (node->contains("items") && (*node)["items"].is_object()) {
      next = &(*node)["items"];
    } else if (node->contains("additionalProperties") &&
               (*node)["additionalProperties"].is_object()) {
      next = &(*node)["additionalProperties"];
    }
    node = Deref(schema, next);
  }
  return node;
}

std::string Join(const std::vector<std::string>& parts, const char* sep) {
  std::string out;
  for (size_t i = 0; i < parts.size(); ++i) {
    if (i) out += sep;
    out += parts[i];
  }
  return out;
}

const Json* ValueAt(const Json& doc, const std::vector<std::string>& segments) {
  const Json* node = &doc;
  for (const std::string& seg : segments) {
    if (node->is_object() && node->contains(seg)) {
      node = &(*node)[seg];
    } else if (node->is_array()) {
      size_t idx = 0;
      try {
        idx = std::stoul(seg);
      } catch (const std::exception&) {
        return nullptr;
      }
      if (idx >= node->size()) return nullptr;
      node = &(*node)[idx];
    } else {
      return nullptr;
    }
  }
  return node;
}

// Makes valijson's reason say what the user must change.
std::string Explain(const Json& doc, const Json& schema, const std::vector<std::string>& segments,
                    const std::string& description) {
  const Json* sub = SubschemaAt(schema, segments);
  const Json* value = ValueAt(doc, segments);
  if (description.find("enum values") != std::string::npos && sub && sub->contains("enum")) {
    std::vector<std::string> accepted;
    for (const Json& v : (*sub)["enum"])
      accepted.push_back(v.is_string() ? v.get<std::string>() : v.dump());
    const std::string shown =
        value ? (value->is_string() ? "'" + value->get<std::string>() + "'" : value->dump())
              : "value";
    return shown + " is not one of " + Join(accepted, ", ");
  }
  if (description.find("could not be validated using 'properties'") != std::string::npos && sub &&
      sub->contains("properties")) {
    std::vector<std::string> accepted;
    for (const auto& [key, unused] : (*sub)["properties"].items()) accepted.push_back(key);
    std::string unknown;
    const auto quote = description.rfind(": '");
    if (quote != std::string::npos) unknown = description.substr(quote + 2);
    while (!unknown.empty() && (unknown.back() == '.')) unknown.pop_back();
    return "unknown key " + unknown + "; accepted keys: " + Join(accepted, ", ");
  }
  return description;
}
}  // namespace

Json Parse(std::string_view text, std::string_view source) {
  try {
    return Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& e) {
    // nlohmann's message already carries "at line L, column C"; keep only its reason part.
    std::string what = e.what();
    const auto pos = what.find("parse error");
    throw Error(kComponent, StrCat(source, ": invalid JSON (byte ", e.byte,
                                   "): ", pos == std::string::npos ? what : what.substr(pos)));
  } catch (const Json::exception& e) {
    // A number too large for a double ("1e400") is not a parse_error: nlohmann names the token
    // but not where it is, so find it.
    std::string what = e.what();
    const auto close = what.find("] ");
    if (close != std::string::npos) what = what.substr(close + 2);
    std::string where;
    const auto q1 = what.find('\''), q2 = what.rfind('\'');
    if (q1 != std::string::npos && q2 > q1) {
      const auto at = text.find(what.substr(q1 + 1, q2 - q1 - 1));
      if (at != std::string_view::npos) {
        const auto nl = text.substr(0, at).rfind('\n');
        where = StrCat(
            " at line ",
            1 + std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n'),
            ", column ", nl == std::string_view::npos ? at + 1 : at - nl, " (byte ", at, ")");
      }
    }
    throw Error(kComponent, StrCat(source, ": invalid JSON", where, ": ", what));
  }
}

Json ParseFile(const std::filesystem::path& path) {
  std::string text;
  try {
    text = ReadFile(path);
  } catch (const Error& e) {
    throw Error(kComponent, e.message());
  }
  return Parse(text, path.string());
}

std::vector<std::string> SchemaNames() {
  std::vector<std::string> names;
  names.reserve(static_cast<size_t>(kEmbeddedSchemaCount));
  for (int i = 0; i < kEmbeddedSchemaCount; ++i) names.emplace_back(kEmbeddedSchemas[i].name);
  return names;
}

const Json& Schema(std::string_view name) {
  static const std::map<std::string, Json, std::less<>> parsed = [] {
    std::map<std::string, Json, std::less<>> m;
    for (int i = 0; i < kEmbeddedSchemaCount; ++i) {
      m.emplace(kEmbeddedSchemas[i].name,
                Parse(kEmbeddedSchemas[i].text,
                      StrCat("schemas/", kEmbeddedSchemas[i].name, ".schema.json")));
    }
    return m;
  }();
  const auto it = parsed.find(name);
  if (it == parsed.end()) {
    throw Error(kComponent,
                StrCat("no schema named '", name, "' (known: ", Join(SchemaNames(), ", "), ")"));
  }
  return it->second;
}

struct CompiledSchema::Impl {
  Json schema;  // kept for the explanations (accepted keys and values)
  valijson::Schema compiled;
};

CompiledSchema::CompiledSchema(const Json& schema) : impl_(std::make_unique<Impl>()) {
  impl_->schema = schema;
  valijson::SchemaParser parser;
  valijson::adapters::NlohmannJsonAdapter schema_adapter(impl_->schema);
  try {
    parser.populateSchema(schema_adapter, impl_->compiled);
  } catch (const std::exception& e) {
    throw Error(kComponent, StrCat("invalid schema: ", e.what()));
  }
}

CompiledSchema::~CompiledSchema() = default;

std::vector<Violation> Check(const Json& doc, const Json& schema) {
  return CompiledSchema(schema).Check(doc);
}

std::vector<Violation> CompiledSchema::Check(const Json& doc) const {
  const Json& schema = impl_->schema;
  valijson::Validator validator;
  valijson::ValidationResults results;
  valijson::adapters::NlohmannJsonAdapter doc_adapter(doc);
  validator.validate(impl_->compiled, doc_adapter, &results);

  struct Raw {
    std::vector<std::string> segments;
    std::string description;
  };
  std::vector<Raw> raw;
  valijson::ValidationResults::Error err;
  while (results.popError(err)) {
    Raw r;
    for (const std::string& c : err.context) {
      if (c == "<root>") continue;
      r.segments.push_back(
          c.size() >= 2 && c.front() == '[' && c.back() == ']' ? c.substr(1, c.size() - 2) : c);
    }
    r.description = err.description;
    raw.push_back(std::move(r));
  }
  // valijson also reports every enclosing node ("Failed to validate against schema associated
  // with property name 'clips'"); keep the innermost reasons, which say what is wrong.
  std::vector<Violation> out;
  for (const Raw& r : raw) {
    const bool has_deeper = std::any_of(raw.begin(), raw.end(), [&](const Raw& o) {
      return o.segments.size() > r.segments.size() &&
             std::equal(r.segments.begin(), r.segments.end(), o.segments.begin());
    });
    const bool wrapper =
        r.description.rfind("Failed to validate against schema associated", 0) == 0 ||
        r.description.rfind("Failed to validate item", 0) == 0;
    if (has_deeper && wrapper) continue;
    Violation v{Join(r.segments, "/"), Explain(doc, schema, r.segments, r.description)};
    const bool dup = std::any_of(out.begin(), out.end(), [&](const Violation& o) {
      return o.path == v.path && o.reason == v.reason;
    });
    if (!dup) out.push_back(std::move(v));
  }
  return out;
}

void Validate(const Json& doc, const Json& schema, std::string_view source, ErrorKind kind) {
  const std::vector<Violation> violations = Check(doc, schema);
  if (violations.empty()) return;
  std::string msg = StrCat(source, ": does not match its schema");
  if (schema.contains("$id")) msg += StrCat(" (", schema["$id"].get<std::string>(), ")");
  msg += ":";
  for (const Violation& v : violations) {
    msg += StrCat("\n  ", v.path.empty() ? "(root)" : v.path, ": ", v.reason);
  }
  throw Error(kComponent, msg, kind);
}

Json LoadValidated(const std::filesystem::path& path, std::string_view schema_name) {
  Json doc = ParseFile(path);
  Validate(doc, Schema(schema_name), path.string());
  return doc;
}

}  // namespace avd::json
