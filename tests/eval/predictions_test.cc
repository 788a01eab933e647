// predictions.jsonl (eval/predictions.cc): a round trip with a mask, and bad lines named by their
// line number.
#include "libavd/eval/predictions.h"

#include <gtest/gtest.h>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"
#include "support/test_support.h"

namespace avd::eval {
namespace {
using nlohmann::json;

TEST(Predictions, RoundTripWithMask) {
  test::TempDir dir;
  Prediction p;
  p.sequence = "s.clip_001";
  p.range_m = 12.5;
  p.t_video_s = 0.8125;
  p.t_audio_s = 0.85;
  p.frame_e = 195;
  p.frame_s = 196;
  p.bbox = cv::Rect(3, 4, 5, 6);
  p.mask = cv::Mat::zeros(10, 12, CV_8U);
  p.mask(cv::Rect(3, 4, 5, 6)).setTo(255);
  p.fps = 60;
  p.interp = "center";
  WritePredictions(dir / "p.jsonl", {p, p});
  const std::vector<Prediction> back = ReadPredictions(dir / "p.jsonl");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[1].line, 2);
  EXPECT_EQ(back[0].sequence, p.sequence);
  EXPECT_DOUBLE_EQ(back[0].t_video_s, p.t_video_s);
  EXPECT_EQ(back[0].bbox, p.bbox);
  EXPECT_EQ(cv::countNonZero(back[0].mask != p.mask), 0);
  EXPECT_EQ(back[0].interp, "center");
  // COCO's column-major runs: the first run is background.
  const json rle = MaskToRle(p.mask);
  EXPECT_EQ(rle["size"], json::array({10, 12}));
  EXPECT_EQ(rle["counts"][0], 3 * 10 + 4);
}

std::string ErrorOf(const std::filesystem::path& p) {
  try {
    ReadPredictions(p);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Predictions, BadLinesAreNamed) {
  test::TempDir dir;
  const std::string good = R"({"sequence": "a", "range_m": 3.5})";
  WriteFileAtomic(dir / "type.jsonl",
                  good + "\n\n" + R"({"sequence": "a", "range_m": "far"})" + "\n");
  const std::string e1 = ErrorOf(dir / "type.jsonl");
  EXPECT_NE(e1.find("type.jsonl: line 3"), std::string::npos) << e1;
  EXPECT_NE(e1.find("range_m"), std::string::npos) << e1;
  WriteFileAtomic(dir / "missing.jsonl", good + "\n" + R"({"range_m": 2})" + "\n");
  const std::string e2 = ErrorOf(dir / "missing.jsonl");
  EXPECT_NE(e2.find("line 2"), std::string::npos) << e2;
  EXPECT_NE(e2.find("sequence"), std::string::npos) << e2;
  WriteFileAtomic(dir / "json.jsonl", good + "\n" + "{\"sequence\": \"a\",\n");
  EXPECT_NE(ErrorOf(dir / "json.jsonl").find("line 2: invalid JSON"), std::string::npos);
  WriteFileAtomic(dir / "rle.jsonl",
                  R"({"sequence": "a", "range_m": 1, "mask": {"size": [4, 4], "counts": [3, 2]}})"
                  "\n");
  EXPECT_NE(ErrorOf(dir / "rle.jsonl").find("line 1: mask/counts"), std::string::npos)
      << ErrorOf(dir / "rle.jsonl");
  WriteFileAtomic(dir / "conf.jsonl", R"({"sequence": "a", "range_m": 1, "confidence": 1.5})"
                                      "\n");
  EXPECT_NE(ErrorOf(dir / "conf.jsonl").find("line 1: confidence"), std::string::npos)
      << ErrorOf(dir / "conf.jsonl");
}

}  // namespace
}  // namespace avd::eval
