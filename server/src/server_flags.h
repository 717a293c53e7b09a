// The command line of lanercnn-server: `--config FILE` (JSON, see
// config.h) and one flag per common setting; flags override the file, which
// overrides the defaults. The token is never a flag value (it would show in
// `ps`): use --auth-token-file or the LANERCNN_AUTH_TOKEN environment
// variable.
#ifndef LANERCNN_SERVER_SRC_SERVER_FLAGS_H_
#define LANERCNN_SERVER_SRC_SERVER_FLAGS_H_

#include <string>

#include "config.h"

namespace lanercnn::server {

struct CommandLine {
  ServerConfig config;
  bool exit_now = false;  // --help, --version or a bad command line.
  int exit_code = 0;      // When exit_now: 0 for help/version, 2 for errors.
  std::string message;    // What to print when exit_now.
};

// `env_token` is the value of LANERCNN_AUTH_TOKEN (null when unset).
CommandLine ParseServerCommandLine(int argc, const char* const* argv, const char* env_token);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_SERVER_FLAGS_H_
