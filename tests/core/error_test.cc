#include "libavd/core/error.h"

#include <gtest/gtest.h>

namespace avd {
namespace {

TEST(Error, MessageStartsWithTheComponent) {
  const Error e("lidar.lvx", "frame 12 at byte 88213: next_offset before current_offset");
  EXPECT_STREQ(e.what(), "lidar.lvx: frame 12 at byte 88213: next_offset before current_offset");
  EXPECT_EQ(e.component(), "lidar.lvx");
  EXPECT_EQ(e.message(), "frame 12 at byte 88213: next_offset before current_offset");
  EXPECT_EQ(e.kind(), ErrorKind::kFailure);
}

TEST(Error, CheckOptionThrowsAUsageError) {
  EXPECT_NO_THROW(CheckOption(true, "x", "never"));
  try {
    CheckOption(false, "pipeline.onset", "window_ms must be > 0");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage);
    EXPECT_STREQ(e.what(), "pipeline.onset: window_ms must be > 0");
  }
}

TEST(StrCat, KeepsMicrosecondsOfAClip) {
  EXPECT_EQ(StrCat("t=", 12.345678, " s"), "t=12.345678 s");
  EXPECT_EQ(StrCat(1, '/', 600), "1/600");
}

}  // namespace
}  // namespace avd
