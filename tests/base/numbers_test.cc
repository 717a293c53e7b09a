#include "lanercnn/base/numbers.h"

#include "gtest/gtest.h"

namespace lanercnn::base {
namespace {

TEST(NumbersTest, AWholeTrimmedFieldParsesAndAnythingElseIsRefused) {
  EXPECT_EQ(TrimWhitespace(" \t 12.5\r\n"), "12.5");
  EXPECT_EQ(TrimWhitespace(" \n "), "");
  EXPECT_EQ(ParseFiniteDouble(" +12.5 "), 12.5);
  EXPECT_EQ(ParseFiniteDouble("-3e2"), -300.0);
  EXPECT_FALSE(ParseFiniteDouble(""));
  EXPECT_FALSE(ParseFiniteDouble("12.5m"));
  EXPECT_FALSE(ParseFiniteDouble("1 2"));
  EXPECT_FALSE(ParseFiniteDouble("++1"));
  EXPECT_FALSE(ParseFiniteDouble("nan"));
  EXPECT_FALSE(ParseFiniteDouble("-inf"));
  EXPECT_FALSE(ParseFiniteDouble("1e999")) << "out of range";
  EXPECT_EQ(ParseInt("-42"), -42);
  EXPECT_EQ(ParseInt(" 7\t"), 7);
  EXPECT_FALSE(ParseInt("4.0"));
  EXPECT_FALSE(ParseInt("3000000000")) << "beyond int";
  EXPECT_EQ(ParseInt64("3000000000"), int64_t{3000000000});
  EXPECT_FALSE(ParseInt64("0x10"));
}

}  // namespace
}  // namespace lanercnn::base
