// JsonFields: strict reading with ranges, nested paths in errors, and the
// same binding writing the config back.
#include "lanercnn/base/json_fields.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace lanercnn::base {
namespace {

using ::testing::HasSubstr;

struct Inner {
  double radius = 1.0;
};
struct Config {
  int count = 3;
  int64_t big = 0;
  uint8_t small = 7;
  double rate = 0.5;
  bool on = false;
  std::string name = "x";
  std::vector<std::string> names;
  std::vector<int> epochs;
  Inner inner;
  int nested_int = 0;
};

JsonFields<Inner> InnerFields() {
  JsonFields<Inner> f("test config");
  f.Number("radius", &Inner::radius, 0.0, 10.0);
  return f;
}

JsonFields<Config> Fields() {
  JsonFields<Config> f("test config");
  f.Integer("count", &Config::count, 1, 10)
      .Integer("big", &Config::big)
      .Integer("small", &Config::small)
      .Number("rate", &Config::rate, 0.0, 1.0)
      .Flag("on", &Config::on)
      .Text("name", &Config::name)
      .TextList("names", &Config::names)
      .IntegerList<int>("epochs", &Config::epochs, 0, 100)
      .Object("inner", &Config::inner, InnerFields())
      .IntegerAt<int>("nested_int", [](auto& c) -> auto& { return c.nested_int; }, -5, 5);
  return f;
}

absl::Status Read(const std::string& text, Config& c) {
  auto j = ParseJsonObject(text, "test config");
  if (!j.ok()) return j.status();
  return Fields().Read(*j, c);
}

TEST(JsonFieldsTest, ReadsEveryKindAndKeepsDefaultsForMissingKeys) {
  Config c;
  ASSERT_TRUE(Read(R"({"count": 4, "big": 9007199254740993, "rate": 0.25, "on": true,
                       "name": "y", "names": ["a", "b"], "epochs": [3, 5],
                       "inner": {"radius": 2.5}, "nested_int": -2})",
                   c)
                  .ok());
  EXPECT_EQ(c.count, 4);
  EXPECT_EQ(c.big, 9007199254740993);  // Exact: not through a double.
  EXPECT_EQ(c.small, 7);               // Not given: the default.
  EXPECT_EQ(c.rate, 0.25);
  EXPECT_TRUE(c.on);
  EXPECT_EQ(c.name, "y");
  EXPECT_EQ(c.names, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(c.epochs, (std::vector<int>{3, 5}));
  EXPECT_EQ(c.inner.radius, 2.5);
  EXPECT_EQ(c.nested_int, -2);
}

TEST(JsonFieldsTest, EveryErrorNamesTheConfigAndTheKeysPath) {
  const std::pair<const char*, const char*> cases[] = {
      {R"({"cuont": 1})", R"(test config: unknown key "cuont")"},
      {R"({"count": 11})", R"(test config: "count" = 11 is outside [1, 10])"},
      {R"({"count": 1.5})", R"(test config: "count" must be an integer)"},
      {R"({"small": 256})", R"(test config: "small" = 256 is outside [0, 255])"},
      {R"({"big": 18446744073709551615})", R"(test config: "big" = 18446744073709551615)"},
      {R"({"rate": "fast"})", R"(test config: "rate" must be a number)"},
      {R"({"rate": 1.5})", R"(test config: "rate" = 1.5 is outside [0, 1])"},
      {R"({"on": 1})", R"(test config: "on" must be true or false)"},
      {R"({"name": 3})", R"(test config: "name" must be a string)"},
      {R"({"names": ["a", 2]})", R"(test config: "names[1]" must be a string)"},
      {R"({"epochs": [1, 101]})", R"(test config: "epochs[1]" = 101 is outside [0, 100])"},
      {R"({"epochs": [1, 2.5]})", R"(test config: "epochs[1]" must be an integer)"},
      {R"({"names": "a"})", R"(test config: "names" must be an array of strings)"},
      {R"({"epochs": 3})", R"(test config: "epochs" must be an array of integers)"},
      {R"({"nested_int": 6})", R"(test config: "nested_int" = 6 is outside [-5, 5])"},
      {R"({"inner": {"radius": 11}})", R"(test config: "inner.radius" = 11 is outside [0, 10])"},
      {R"({"inner": {"raduis": 1}})", R"(test config: unknown key "inner.raduis")"},
      {R"({"inner": 3})", R"(test config: "inner" must be an object)"},
      {R"([1])", "test config: not a JSON object"},
      {R"({"count": )", "test config: not valid JSON"},
  };
  for (const auto& [text, message] : cases) {
    Config c;
    const absl::Status s = Read(text, c);
    EXPECT_TRUE(absl::IsInvalidArgument(s)) << text;
    EXPECT_THAT(s.message(), HasSubstr(message)) << text;
  }
}

TEST(JsonFieldsTest, WritesBackWhatItReads) {
  Config c;
  c.count = 9;
  c.names = {"q"};
  c.inner.radius = 4.0;
  const Json written = Fields().Write(c);
  EXPECT_EQ(written["count"], 9);
  EXPECT_EQ(written["inner"]["radius"], 4.0);
  Config back;
  ASSERT_TRUE(Fields().Read(written, back).ok());
  EXPECT_EQ(back.count, 9);
  EXPECT_EQ(back.names, c.names);
  EXPECT_EQ(back.inner.radius, 4.0);
  EXPECT_EQ(Fields().Keys().size(), 10u);
}

}  // namespace
}  // namespace lanercnn::base
