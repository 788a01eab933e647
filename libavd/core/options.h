// Options declared once. A tool's options struct (BuildOptions, SynthOptions) has one
// options::Table that binds each configurable field to its place in the config document
// ("lidar/search_radius_m"), its range, its doc and, where the tool has one, its command-line
// flag. Everything else is derived from that one declaration:
//   - Apply(config, &o): the config file onto the struct (validated against Schema() first);
//   - ToJson(o): the struct as a config document (what a dataset card or truth.json records);
//   - Check(o): every field inside its declared range, with a message naming the key;
//   - Schema(): the JSON schema of the config file (schemas/*-config.schema.json is this, printed
//     by `avd-synth --config-schema` / `avd-build --config-schema`; a test keeps them equal);
//   - cli::TableFlags: the flags, with their ranges and defaults (libavd/cli/parse.h).
// The default of each field is the struct's own initialiser: the table reads it from T{}.
// Rules across fields (min < max, crop even) stay in the struct's Check(), after the table's.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace avd::options {

// A closed range [lo, hi], or (lo, hi] when lo_open; bounds of any numeric type (a seed's
// 2^63 - 1 stays exact). Integral bounds print as integers.
struct Range {
  nlohmann::json lo, hi;
  bool lo_open = false;
};
template <class A, class B>
Range In(A lo, B hi) {
  return {lo, hi, false};
}
template <class A, class B>
Range Above(A lo, B hi) {
  return {lo, hi, true};
}

// The leaf schema of a number or whole number in `r`.
nlohmann::json NumberSchema(const Range& r, bool whole);
// The leaf schema of a list of `item`s, [min_items, max_items] long (max 0: unbounded).
nlohmann::json ArraySchema(const nlohmann::json& item, int min_items, int max_items);
// Whether `value` satisfies the leaf `schema` (type, bounds, enum, items); else throws a
// usage-kind avd::Error from `component` naming `key` (dotted) and the rule.
void CheckValue(const nlohmann::json& value, const nlohmann::json& schema, const std::string& key,
                const std::string& component);
// The dotted form of a key ("lidar/min_points" -> "lidar.min_points"), as messages name it.
std::string Dotted(const std::string& key);

struct FieldInfo {
  std::string key;   // "lidar/search_radius_m": the JSON pointer below the document, no '/'
  std::string flag;  // "--clips" where the tool has a flag for it; else empty
  std::string doc;
  nlohmann::json schema;  // the leaf schema: type, bounds, items, enum
};

// Non-template parts (options.cc). ValidateConfig: `config` against `schema`, a usage error
// naming `what` and the JSON path. ConfigSchema: the draft-07 document for the fields, each leaf
// with its description and default, every object closed (additionalProperties false).
void ValidateConfig(const nlohmann::json& config, const nlohmann::json& schema,
                    const std::string& what);
nlohmann::json ConfigSchema(const std::string& title, const std::string& id,
                            const std::vector<std::pair<FieldInfo, nlohmann::json>>& leaves);

template <class T>
class Table {
 public:
  struct Field : FieldInfo {
    std::function<void(const nlohmann::json&, T&)> set;
    std::function<nlohmann::json(const T&)> get;
  };

  // `component` prefixes messages ("synth.options"); `title` and `id` head the schema.
  Table(std::string component, std::string title, std::string id)
      : component_(std::move(component)), title_(std::move(title)), id_(std::move(id)) {}

  // A number (double) or whole number (any integer type) field. `ref` maps T& to the member.
  template <class Ref>
  Table& Number(const std::string& key, Ref ref, const Range& r, const std::string& doc = "") {
    return Add<Ref>(key, ref, NumberSchema(r, false), doc);
  }
  template <class Ref>
  Table& Whole(const std::string& key, Ref ref, const Range& r, const std::string& doc = "") {
    return Add<Ref>(key, ref, NumberSchema(r, true), doc);
  }
  template <class Ref>
  Table& Bool(const std::string& key, Ref ref, const std::string& doc = "") {
    return Add<Ref>(key, ref, {{"type", "boolean"}}, doc);
  }
  // A string field holding one of `names`.
  template <class Ref>
  Table& OneOf(const std::string& key, Ref ref, const std::vector<std::string>& names,
               const std::string& doc = "") {
    return Add<Ref>(key, ref, {{"enum", names}}, doc);
  }
  // An enum field written by name: `parse` and `name` convert.
  template <class Ref, class Parse, class Name>
  Table& Enum(const std::string& key, Ref ref, const std::vector<std::string>& names, Parse parse,
              Name name, const std::string& doc = "") {
    Field f = Info(key, {{"enum", names}}, doc);
    f.set = [ref, parse](const nlohmann::json& j, T& o) { ref(o) = parse(j.get<std::string>()); };
    f.get = [ref, name](const T& o) { return nlohmann::json(name(ref(const_cast<T&>(o)))); };
    return Push(std::move(f));
  }
  // A [lo, hi] pair held in two fields.
  template <class RefLo, class RefHi>
  Table& Pair(const std::string& key, RefLo lo, RefHi hi, const Range& item,
              const std::string& doc = "") {
    Field f = Info(key, ArraySchema(NumberSchema(item, false), 2, 2), doc);
    f.set = [lo, hi](const nlohmann::json& j, T& o) {
      lo(o) = j.at(0).get<double>();
      hi(o) = j.at(1).get<double>();
    };
    f.get = [lo, hi](const T& o) {
      return nlohmann::json::array({lo(const_cast<T&>(o)), hi(const_cast<T&>(o))});
    };
    return Push(std::move(f));
  }
  // A vector field, each item of `item` schema, [min_items, max_items] long (max 0: unbounded).
  template <class Ref>
  Table& List(const std::string& key, Ref ref, const nlohmann::json& item, int min_items,
              int max_items, const std::string& doc = "") {
    return Add<Ref>(key, ref, ArraySchema(item, min_items, max_items), doc);
  }
  // Any other shape: the leaf schema and both conversions given.
  Table& Custom(const std::string& key, const nlohmann::json& schema,
                std::function<void(const nlohmann::json&, T&)> set,
                std::function<nlohmann::json(const T&)> get, const std::string& doc = "") {
    Field f = Info(key, schema, doc);
    f.set = std::move(set);
    f.get = std::move(get);
    return Push(std::move(f));
  }
  // Gives the last field declared a command-line flag.
  Table& Flag(const std::string& flag) {
    fields_.back().flag = flag;
    return *this;
  }

  // The config document onto `o`: validated against Schema() (a usage error naming the JSON path
  // and `what`), then each key that is there set.
  void Apply(const nlohmann::json& config, T* o, const std::string& what) const {
    ValidateConfig(config, Schema(), what);
    for (const Field& f : fields_) {
      const nlohmann::json::json_pointer p("/" + f.key);
      if (config.contains(p)) f.set(config.at(p), *o);
    }
  }
  nlohmann::json ToJson(const T& o) const {
    nlohmann::json out = nlohmann::json::object();
    for (const Field& f : fields_) out[nlohmann::json::json_pointer("/" + f.key)] = f.get(o);
    return out;
  }
  void Check(const T& o) const {
    for (const Field& f : fields_) CheckValue(f.get(o), f.schema, f.key, component_);
  }
  nlohmann::json Schema() const {
    std::vector<std::pair<FieldInfo, nlohmann::json>> leaves;
    const T defaults{};
    for (const Field& f : fields_) leaves.emplace_back(f, f.get(defaults));
    return ConfigSchema(title_, id_, leaves);
  }
  std::vector<FieldInfo> Fields() const { return {fields_.begin(), fields_.end()}; }

 private:
  Field Info(const std::string& key, const nlohmann::json& schema, const std::string& doc) const {
    Field f;
    f.key = key;
    f.schema = schema;
    f.doc = doc;
    return f;
  }
  template <class Ref>
  Table& Add(const std::string& key, Ref ref, const nlohmann::json& schema,
             const std::string& doc) {
    Field f = Info(key, schema, doc);
    f.set = [ref](const nlohmann::json& j, T& o) {
      auto& v = ref(o);
      v = j.get<std::decay_t<decltype(v)>>();
    };
    f.get = [ref](const T& o) { return nlohmann::json(ref(const_cast<T&>(o))); };
    return Push(std::move(f));
  }
  Table& Push(Field f) {
    fields_.push_back(std::move(f));
    return *this;
  }
  std::string component_, title_, id_;
  std::vector<Field> fields_;
};

}  // namespace avd::options
