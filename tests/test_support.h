// Helpers shared by the test suites: where fixtures and the real data live.
//
// Real-data tests call RequireData("interaction/maps") and skip with a clear
// message when $LANERCNN_DATA (default ../shared/data) lacks that folder.
#ifndef LANERCNN_TESTS_TEST_SUPPORT_H_
#define LANERCNN_TESTS_TEST_SUPPORT_H_

#include <filesystem>
#include <string>

#include "gtest/gtest.h"

namespace lanercnn::testing {

// The real-data root: $LANERCNN_DATA, else ../shared/data beside the checkout.
std::filesystem::path DataDir();
// <source tree>/tests/fixtures/<name>
std::filesystem::path FixturePath(const std::string& name);
// <source tree>/<relative>
std::filesystem::path SourcePath(const std::string& relative);
// A fresh empty directory under the test temp dir, removed by nobody (ctest's
// temp dir is disposable).
std::filesystem::path MakeTempDir(const std::string& prefix);
// Reads a whole file (no gunzip); fails the test when missing.
std::string ReadTextFile(const std::filesystem::path& path);

}  // namespace lanercnn::testing

// Skips the current test when DataDir()/relative does not exist.
#define LANERCNN_REQUIRE_DATA(relative)                                                   \
  do {                                                                                    \
    const auto _p = ::lanercnn::testing::DataDir() / (relative);                          \
    if (!std::filesystem::exists(_p)) {                                                   \
      GTEST_SKIP() << "real data not present: " << _p                                     \
                   << " (set LANERCNN_DATA to a folder laid out like shared/data)";       \
    }                                                                                     \
  } while (0)

#endif  // LANERCNN_TESTS_TEST_SUPPORT_H_
