// Where the shared real-data tree is read from at run time: $LANERCNN_DATA
// when it is set and not empty, else ../shared/data relative to the current
// directory (the layout beside a checkout). Nothing of that data is ever
// part of the build; every tool that reads it asks here.
#ifndef LANERCNN_BASE_DATA_PATH_H_
#define LANERCNN_BASE_DATA_PATH_H_

#include <filesystem>

namespace lanercnn::base {

inline constexpr char kDataEnvVar[] = "LANERCNN_DATA";
inline constexpr char kDefaultDataDir[] = "../shared/data";

std::filesystem::path DataRoot();

}  // namespace lanercnn::base

#endif  // LANERCNN_BASE_DATA_PATH_H_
