#include "test_support.h"

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <unistd.h>

namespace lanercnn::testing {

std::filesystem::path DataDir() {
  if (const char* env = std::getenv("LANERCNN_DATA"); env != nullptr && *env != '\0') {
    return env;
  }
  return LANERCNN_DEFAULT_DATA;
}

std::filesystem::path FixturePath(const std::string& name) {
  return std::filesystem::path(LANERCNN_SOURCE_DIR) / "tests" / "fixtures" / name;
}

std::filesystem::path SourcePath(const std::string& relative) {
  return std::filesystem::path(LANERCNN_SOURCE_DIR) / relative;
}

std::filesystem::path MakeTempDir(const std::string& prefix) {
  static std::atomic<int> counter{0};
  const auto base = std::filesystem::temp_directory_path();
  const auto dir = base / (prefix + "-" + std::to_string(::getpid()) + "-" +
                           std::to_string(counter.fetch_add(1)));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

std::string ReadTextFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in.good()) << "cannot open " << path;
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace lanercnn::testing
