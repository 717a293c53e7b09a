#include "lanercnn/base/data_path.h"

#include <cstdlib>
#include <optional>
#include <string>

#include "gtest/gtest.h"

namespace lanercnn::base {
namespace {

// Restores $LANERCNN_DATA when the test ends.
class DataEnv {
 public:
  DataEnv() {
    if (const char* v = std::getenv(kDataEnvVar)) saved_ = v;
  }
  ~DataEnv() {
    if (saved_) {
      setenv(kDataEnvVar, saved_->c_str(), 1);
    } else {
      unsetenv(kDataEnvVar);
    }
  }

 private:
  std::optional<std::string> saved_;
};

TEST(DataRootTest, TheEnvironmentWinsAndAnEmptyValueMeansTheDefault) {
  DataEnv restore;
  setenv(kDataEnvVar, "/srv/recordings", 1);
  EXPECT_EQ(DataRoot(), std::filesystem::path("/srv/recordings"));
  setenv(kDataEnvVar, "", 1);
  EXPECT_EQ(DataRoot(), std::filesystem::path("../shared/data"));
  unsetenv(kDataEnvVar);
  EXPECT_EQ(DataRoot(), std::filesystem::path("../shared/data"));
}

}  // namespace
}  // namespace lanercnn::base
