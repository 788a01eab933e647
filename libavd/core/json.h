// JSON documents (nlohmann) validated against the suite's schemas (valijson). Every error names
// the file, the JSON path ("clips/3/material") and the reason, before any work starts.
#pragma once

#include <cmath>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "libavd/core/error.h"

namespace avd::json {

using Json = nlohmann::json;

// A number as JSON: the value when finite, null otherwise (JSON has no NaN or infinity; a
// missing measurement, such as a ZED baseline without a depth map, is written as null).
inline Json NumberOrNull(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

// Parses `text`; `source` (usually a file name) starts the error message.
Json Parse(std::string_view text, std::string_view source);
// Reads and parses a file.
Json ParseFile(const std::filesystem::path& path);

// One schema violation: where (JSON pointer-like path without the leading '/', "" for the root)
// and why.
struct Violation {
  std::string path;
  std::string reason;
};

// Names of the schemas compiled into the suite (from schemas/*.schema.json: "session", ...).
std::vector<std::string> SchemaNames();
// The embedded schema `name`; throws for an unknown name.
const Json& Schema(std::string_view name);

// Every violation of `doc` against `schema` (a JSON Schema draft 7 document). Enum and
// unknown-key violations list the accepted values.
std::vector<Violation> Check(const Json& doc, const Json& schema);

// A schema compiled once, for checking many documents against it (one per line of a JSONL file).
class CompiledSchema {
 public:
  explicit CompiledSchema(const Json& schema);
  ~CompiledSchema();
  CompiledSchema(const CompiledSchema&) = delete;
  CompiledSchema& operator=(const CompiledSchema&) = delete;
  // As Check(doc, schema).
  std::vector<Violation> Check(const Json& doc) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};
// Throws an Error naming `source`, each violation's path and its reason. `kind`: kUsage for
// files that stand for options (a --config file), whose mistakes are usage errors (exit 2).
void Validate(const Json& doc, const Json& schema, std::string_view source,
              ErrorKind kind = ErrorKind::kFailure);
// ParseFile + Validate against the embedded schema `schema_name`.
Json LoadValidated(const std::filesystem::path& path, std::string_view schema_name);

}  // namespace avd::json
