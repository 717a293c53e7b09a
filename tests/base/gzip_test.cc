#include "lanercnn/base/gzip.h"

#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace lanercnn::base {
namespace {

TEST(GzipTest, InflatesInPiecesOfAnySize) {
  std::string text;
  for (int i = 0; i < 20000; ++i) text += "lane " + std::to_string(i) + ",1.5,2.5\n";
  const std::string gz = Gzip(text);
  ASSERT_TRUE(HasGzipMagic(gz));
  EXPECT_FALSE(HasGzipMagic(text));
  for (size_t piece : {size_t{1}, size_t{7}, size_t{4096}, gz.size()}) {
    GzipInflater inflater("map.csv.gz", {});
    std::string out;
    for (size_t i = 0; i < gz.size(); i += piece) {
      ASSERT_TRUE(inflater.Feed(std::string_view(gz).substr(i, piece), out).ok()) << piece;
    }
    EXPECT_TRUE(inflater.Finish().ok());
    EXPECT_EQ(out, text) << piece;
  }
  std::string whole;
  EXPECT_TRUE(Gunzip(gz, "map.csv.gz", {}, whole).ok());
  EXPECT_EQ(whole, text);
}

TEST(GzipTest, ABombIsRefusedEarlyByTheRatioBound) {
  const std::string gz = Gzip(std::string(size_t{200} << 20, '\0'));  // ~200 KB compressed.
  GzipInflater inflater("bomb.osm.gz", {});
  std::string out;
  absl::Status s;
  size_t fed = 0;
  for (; fed < gz.size() && s.ok(); fed += 65536) {
    s = inflater.Feed(std::string_view(gz).substr(fed, 65536), out);
  }
  EXPECT_TRUE(absl::IsResourceExhausted(s)) << s;
  EXPECT_THAT(std::string(s.message()), ::testing::HasSubstr("times its"));
  // Refused after the ratio floor, long before the 512 MiB output bound.
  EXPECT_LT(out.size(), size_t{24} << 20);
  EXPECT_LE(fed, size_t{65536});
}

TEST(GzipTest, BoundsTruncationAndGarbageAreNamed) {
  const std::string gz = Gzip(std::string(100000, 'a'));
  InflateLimits small;
  small.max_output_bytes = 1000;
  std::string out;
  absl::Status over = Gunzip(gz, "a.gz", small, out);
  EXPECT_TRUE(absl::IsResourceExhausted(over));
  EXPECT_THAT(std::string(over.message()), ::testing::HasSubstr("a.gz inflates to more than 1000"));
  absl::Status truncated = Gunzip(gz.substr(0, gz.size() / 2), "a.gz", {}, out);
  EXPECT_THAT(std::string(truncated.message()), ::testing::HasSubstr("truncated gzip data"));
  absl::Status garbage = Gunzip("\x1f\x8bnot gzip at all", "b.gz", {}, out);
  EXPECT_TRUE(absl::IsInvalidArgument(garbage));
  EXPECT_THAT(std::string(garbage.message()), ::testing::HasSubstr("b.gz: not valid gzip data"));
  absl::Status trailing = Gunzip(gz + "extra", "c.gz", {}, out);
  EXPECT_THAT(std::string(trailing.message()), ::testing::HasSubstr("after the end"));
}

}  // namespace
}  // namespace lanercnn::base
