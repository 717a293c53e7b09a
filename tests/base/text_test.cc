#include "lanercnn/base/text.h"

#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace lanercnn::base {
namespace {

using ::testing::EndsWith;
using ::testing::StartsWith;

TEST(TextTest, Utf8AcceptsShortestFormsOnly) {
  EXPECT_TRUE(IsValidUtf8(""));
  EXPECT_TRUE(IsValidUtf8("plain ascii"));
  EXPECT_TRUE(IsValidUtf8("Stra\xc3\x9f" "e \xe2\x82\xac \xf0\x9f\x9a\x97"));
  EXPECT_FALSE(IsValidUtf8("\xc3\x28"));              // Bad continuation.
  EXPECT_FALSE(IsValidUtf8("\xc0\xaf"));              // Overlong '/'.
  EXPECT_FALSE(IsValidUtf8("\xed\xa0\x80"));          // Surrogate.
  EXPECT_FALSE(IsValidUtf8("\xf4\x90\x80\x80"));      // Above U+10FFFF.
  EXPECT_FALSE(IsValidUtf8("\xe2\x82"));              // Truncated at the end.
  EXPECT_FALSE(IsValidUtf8("\xff"));
}

TEST(TextTest, EscapeControlShowsControlAndInvalidBytes) {
  EXPECT_EQ(EscapeControl("ok"), "ok");
  EXPECT_EQ(EscapeControl(std::string("a\0b", 3)), "a\\x00b");
  EXPECT_EQ(EscapeControl("\x1b[31mred"), "\\x1b[31mred");
  EXPECT_EQ(EscapeControl("tab\there"), "tab\\x09here");
  EXPECT_EQ(EscapeControl("tab\there", true), "tab\there");
  EXPECT_EQ(EscapeControl("back\\slash"), "back\\\\slash");
  EXPECT_EQ(EscapeControl("\xc3\x28"), "\\xc3(");
  EXPECT_EQ(EscapeControl("\xe2\x82\xac"), "\xe2\x82\xac");
  EXPECT_TRUE(IsValidUtf8(EscapeControl("\xff\xfe\x80 mixed \xc3\xa9")));
}

TEST(TextTest, AbbreviateBoundsBytesAtACharacterBoundary) {
  EXPECT_EQ(Abbreviate("short", 64), "short");
  const std::string long_text(1000, 'x');
  const std::string a = Abbreviate(long_text, 64);
  EXPECT_LE(a.size(), 64u);
  EXPECT_THAT(a, EndsWith("more bytes)"));
  EXPECT_THAT(a, StartsWith("xxxx"));
  // Two-byte characters: the cut never splits one.
  std::string accents;
  for (int i = 0; i < 500; ++i) accents += "\xc3\xa9";
  const std::string b = Abbreviate(accents, 65);
  EXPECT_LE(b.size(), 65u);
  EXPECT_TRUE(IsValidUtf8(b));
}

TEST(TextTest, EchoSafeIsEscapedBoundedAndCountsWhatItLeftOut) {
  EXPECT_EQ(EchoSafe("map\x1b", 64), "map\\x1b");
  const std::string huge(1 << 20, '\0');
  const std::string e = EchoSafe(huge, 200);
  EXPECT_LE(e.size(), 200u);
  EXPECT_THAT(e, StartsWith("\\x00\\x00"));
  // The count is of input bytes: what was shown plus what was left out is all of it.
  const size_t shown = (e.find("...") / 4);
  EXPECT_THAT(e, EndsWith(std::to_string(huge.size() - shown) + " more bytes)"));
  // Text that fits after escaping is never abbreviated.
  const std::string exact(100, 'y');
  EXPECT_EQ(EchoSafe(exact, 100), exact);
}

}  // namespace
}  // namespace lanercnn::base
