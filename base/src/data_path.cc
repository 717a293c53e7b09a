#include "lanercnn/base/data_path.h"

#include <cstdlib>

namespace lanercnn::base {

std::filesystem::path DataRoot() {
  const char* env = std::getenv(kDataEnvVar);
  return env != nullptr && *env != '\0' ? std::filesystem::path(env)
                                        : std::filesystem::path(kDefaultDataDir);
}

}  // namespace lanercnn::base
