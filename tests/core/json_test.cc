#include "libavd/core/json.h"

#include <gtest/gtest.h>

#include <fstream>

#include "libavd/core/error.h"
#include "support/test_support.h"

namespace avd::json {
namespace {

const Json kSchema = Json::parse(R"({
  "$schema": "http://json-schema.org/draft-07/schema#",
  "type": "object",
  "required": ["clips"],
  "additionalProperties": false,
  "properties": {
    "name": {"type": "string"},
    "clips": {"type": "array", "items": {"$ref": "#/definitions/clip"}}
  },
  "definitions": {
    "clip": {
      "type": "object",
      "required": ["path", "material"],
      "properties": {
        "path": {"type": "string"},
        "material": {"enum": ["wood", "metal", "foam", "rubber", "plastic", "paper"]},
        "range_m": {"type": "number", "minimum": 0}
      }
    }
  }
})");

TEST(Json, ValidDocumentHasNoViolations) {
  const Json doc = Json::parse(R"({"clips": [{"path": "clips/a.mov", "material": "wood"}]})");
  EXPECT_TRUE(Check(doc, kSchema).empty());
}

TEST(Json, ViolationsNameTheJsonPathAndTheAcceptedValues) {
  const Json doc = Json::parse(R"({"clips": [
      {"path": "a.mov", "material": "wood"}, {"path": "b.mov", "material": "metal"},
      {"path": "c.mov", "material": "wood"}, {"path": "d.mov", "material": "woood"},
      {"path": "e.mov", "material": "foam", "range_m": -2}]})");
  const auto v = Check(doc, kSchema);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[0].path, "clips/3/material");
  EXPECT_EQ(v[0].reason, "'woood' is not one of wood, metal, foam, rubber, plastic, paper");
  EXPECT_EQ(v[1].path, "clips/4/range_m");
}

TEST(Json, UnknownKeyListsTheAcceptedKeys) {
  const Json doc = Json::parse(R"({"clips": [], "nmae": "x"})");
  const auto v = Check(doc, kSchema);
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0].path, "");
  EXPECT_NE(v[0].reason.find("'nmae'"), std::string::npos) << v[0].reason;
  EXPECT_NE(v[0].reason.find("accepted keys: clips, name"), std::string::npos) << v[0].reason;
}

TEST(Json, ValidateThrowsNamingTheSource) {
  const Json doc = Json::parse(R"({"clips": [{"path": "a.mov"}]})");
  try {
    Validate(doc, kSchema, "session/session.json");
    FAIL();
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.component(), "core.json");
    EXPECT_NE(what.find("session/session.json"), std::string::npos) << what;
    EXPECT_NE(what.find("clips/0"), std::string::npos) << what;
    EXPECT_NE(what.find("material"), std::string::npos) << what;
  }
}

TEST(Json, ParseErrorsGiveFileLineAndColumn) {
  test::TempDir dir;
  const auto path = dir / "bad.json";
  std::ofstream(path) << "{\n  \"clips\": [1, 2,,]\n}\n";
  try {
    ParseFile(path);
    FAIL();
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad.json"), std::string::npos) << what;
    EXPECT_NE(what.find("line 2"), std::string::npos) << what;
  }
  EXPECT_THROW(ParseFile(dir / "missing.json"), Error);
}

TEST(Json, EmbeddedSchemasAreThere) {
  const auto names = SchemaNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "probe"), names.end());
  EXPECT_EQ(Schema("probe")["title"], "avd-probe --json output");
  EXPECT_THROW(Schema("no-such-schema"), Error);
}

}  // namespace
}  // namespace avd::json
