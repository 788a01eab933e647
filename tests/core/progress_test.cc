#include "libavd/core/progress.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace avd {
namespace {

std::string Contents(std::FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::string s;
  int c;
  while ((c = std::fgetc(f)) != EOF) s += static_cast<char>(c);
  return s;
}

TEST(Progress, DrawsPercentAndCountOnATerminal) {
  std::FILE* f = std::tmpfile();
  {
    Progress p("decode", 200, /*enabled=*/true, f);
    p.Advance(50);
    p.Set(200);
  }
  const std::string out = Contents(f);
  std::fclose(f);
  EXPECT_NE(out.find("decode"), std::string::npos) << out;
  EXPECT_NE(out.find("100% (200/200)"), std::string::npos) << out;
  EXPECT_EQ(out.back(), '\n');
}

TEST(Progress, SilentWhenNotATerminal) {
  std::FILE* f = std::tmpfile();
  {
    Progress p("decode", 10, /*enabled=*/false, f);
    p.Advance(10);
  }
  EXPECT_EQ(Contents(f), "");
  std::fclose(f);
}

}  // namespace
}  // namespace avd
