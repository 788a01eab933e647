// options::Table: one declaration per field, and what is derived from it (apply, to-JSON, check,
// schema) holding the declared keys, ranges and defaults.
#include "libavd/core/options.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "libavd/core/error.h"

namespace avd::options {
namespace {
using nlohmann::json;

enum class Mode { kFast, kSlow };
Mode ParseMode(const std::string& s) { return s == "slow" ? Mode::kSlow : Mode::kFast; }
const char* ModeName(Mode m) { return m == Mode::kSlow ? "slow" : "fast"; }

struct Knobs {
  int count = 3;
  double gain = 0.5;
  uint64_t seed = 1;
  std::string codec = "aac";
  Mode mode = Mode::kFast;
  std::vector<double> edges = {10, 30};
  double lo_m = 2, hi_m = 65;
  bool noise = true;
};

const Table<Knobs>& Knob() {
  static const Table<Knobs> table = [] {
    Table<Knobs> t("test.knobs", "knobs", "https://example/knobs.json");
    t.Whole(
         "count", [](Knobs & k) -> auto& { return k.count; }, In(1, 100), "how many")
        .Flag("--count");
    t.Number(
        "audio/gain", [](Knobs & k) -> auto& { return k.gain; }, Above(0, 1), "gain");
    t.Whole(
        "seed", [](Knobs & k) -> auto& { return k.seed; },
        In(0, std::numeric_limits<int64_t>::max()));
    t.OneOf("audio/codec", [](Knobs & k) -> auto& { return k.codec; }, {"aac", "pcm"});
    t.Enum(
        "mode", [](Knobs & k) -> auto& { return k.mode; }, {"fast", "slow"}, ParseMode, ModeName);
    t.List(
        "edges_m", [](Knobs & k) -> auto& { return k.edges; }, NumberSchema(Above(0, 1000), false),
        1, 3);
    t.Pair(
        "scene/range_m", [](Knobs & k) -> auto& { return k.lo_m; },
        [](Knobs & k) -> auto& { return k.hi_m; }, In(0, 200));
    t.Bool(
        "audio/noise", [](Knobs & k) -> auto& { return k.noise; });
    return t;
  }();
  return table;
}

// The message of the usage error `f` throws; empty when it throws none.
template <class F>
std::string UsageError(F f) {
  try {
    f();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage) << e.what();
    return e.what();
  }
  return "";
}

TEST(OptionTable, ToJsonNestsByKeyAndApplyReadsItBack) {
  Knobs k;
  k.count = 7;
  k.gain = 0.25;
  k.seed = 9223372036854775807ULL;
  k.codec = "pcm";
  k.mode = Mode::kSlow;
  k.edges = {5};
  k.lo_m = 3;
  k.hi_m = 12;
  k.noise = false;
  const json doc = Knob().ToJson(k);
  EXPECT_EQ(doc["audio"]["gain"], 0.25);
  EXPECT_EQ(doc["audio"]["codec"], "pcm");
  EXPECT_EQ(doc["scene"]["range_m"], json::array({3.0, 12.0}));
  EXPECT_EQ(doc["mode"], "slow");
  Knobs back;
  Knob().Apply(doc, &back, "knobs file");
  EXPECT_EQ(Knob().ToJson(back), doc);
  EXPECT_EQ(back.seed, 9223372036854775807ULL) << "a seed keeps all 63 bits";
  EXPECT_EQ(back.mode, Mode::kSlow);
}

TEST(OptionTable, ApplySetsOnlyTheKeysGiven) {
  Knobs k;
  Knob().Apply(json{{"audio", {{"noise", false}}}}, &k, "knobs file");
  EXPECT_FALSE(k.noise);
  EXPECT_EQ(k.count, 3);
  EXPECT_EQ(k.codec, "aac");
}

TEST(OptionTable, ApplyRefusesWhatTheSchemaRefuses) {
  Knobs k;
  for (const json& bad : {json{{"cuont", 3}}, json{{"count", 0}}, json{{"count", 2.5}},
                          json{{"audio", {{"gain", 0}}}}, json{{"audio", {{"codec", "mp3"}}}},
                          json{{"edges_m", json::array()}}, json{{"scene", {{"x", 1}}}}}) {
    const std::string msg = UsageError([&] { Knob().Apply(bad, &k, "knobs file"); });
    EXPECT_NE(msg.find("knobs file"), std::string::npos) << bad.dump() << ": " << msg;
  }
  EXPECT_EQ(k.count, 3) << "a refused document sets nothing";
}

TEST(OptionTable, CheckCoversEveryFieldAndNamesTheKey) {
  EXPECT_EQ(UsageError([] { Knob().Check(Knobs{}); }), "") << "the defaults are valid";
  struct Case {
    void (*spoil)(Knobs&);
    const char* says;
  };
  const Case cases[] = {
      {[](Knobs& k) { k.count = 101; }, "count must lie in [1, 100], not 101"},
      {[](Knobs& k) { k.gain = 0; }, "audio.gain must lie in (0, 1], not 0.0"},
      {[](Knobs& k) { k.gain = std::nan(""); }, "audio.gain must lie in (0, 1]"},
      {[](Knobs& k) { k.seed = std::numeric_limits<uint64_t>::max(); }, "seed must lie in"},
      {[](Knobs& k) { k.codec = "mp3"; }, "audio.codec must be one of aac, pcm, not 'mp3'"},
      {[](Knobs& k) {
         k.edges = {1, 2, 3, 4};
       },
       "edges_m must hold 1 to 3 items, not 4"},
      {[](Knobs& k) {
         k.edges = {1, -2};
       },
       "edges_m.1 must lie in (0, 1000]"},
      {[](Knobs& k) { k.hi_m = 500; }, "scene.range_m.1 must lie in [0, 200]"},
  };
  for (const Case& c : cases) {
    Knobs k;
    c.spoil(k);
    const std::string msg = UsageError([&] { Knob().Check(k); });
    EXPECT_NE(msg.find(c.says), std::string::npos) << msg;
    EXPECT_EQ(msg.rfind("test.knobs: ", 0), 0u) << msg;
  }
}

TEST(OptionTable, SchemaIsTheDeclaration) {
  const json s = Knob().Schema();
  EXPECT_EQ(s["$id"], "https://example/knobs.json");
  EXPECT_EQ(s["additionalProperties"], false);
  const json& gain = s["properties"]["audio"]["properties"]["gain"];
  EXPECT_EQ(s["properties"]["audio"]["additionalProperties"], false);
  EXPECT_EQ(gain["type"], "number");
  EXPECT_TRUE(gain["exclusiveMinimum"].is_number_integer()) << "integral bounds print as such";
  EXPECT_EQ(gain["maximum"], 1);
  EXPECT_EQ(gain["default"], 0.5) << "the default is the struct's initialiser";
  EXPECT_EQ(gain["description"], "gain");
  EXPECT_EQ(s["properties"]["seed"]["maximum"].get<int64_t>(), std::numeric_limits<int64_t>::max());
  EXPECT_EQ(s["properties"]["mode"]["enum"], json::array({"fast", "slow"}));
  EXPECT_EQ(s["properties"]["scene"]["properties"]["range_m"]["default"], json::array({2.0, 65.0}));
  ASSERT_EQ(Knob().Fields().size(), 8u);
  EXPECT_EQ(Knob().Fields()[0].flag, "--count");
  EXPECT_EQ(Knob().Fields()[1].flag, "");
}

}  // namespace
}  // namespace avd::options
