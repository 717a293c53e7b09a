// Process helpers for the end-to-end tests that run the real binaries: a
// shell command with its output captured, and lanercnn-server as a child
// process whose log says where it listens.
#ifndef LANERCNN_TESTS_E2E_PROCESS_SUPPORT_H_
#define LANERCNN_TESTS_E2E_PROCESS_SUPPORT_H_

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::testing {

inline std::string Slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Runs a shell command; returns its exit code, stdout in `out`.
inline int Sh(const std::string& command, std::string* out = nullptr) {
  const auto dir = MakeTempDir("cli_run");
  const std::string stdout_path = (dir / "stdout").string();
  const int rc =
      std::system((command + " > " + stdout_path + " 2>" + (dir / "stderr").string()).c_str());
  if (out != nullptr) *out = Slurp(stdout_path);
  if (rc != 0) {
    std::cerr << "command failed (" << rc << "): " << command << "\n"
              << Slurp(stdout_path) << Slurp(dir / "stderr");
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

class ServerProcess {
 public:
  ServerProcess(const std::filesystem::path& dir, const std::vector<std::string>& args)
      : log_(dir / "server.log") {
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 2);
      dup2(fd, 1);
      std::vector<char*> argv;
      std::string bin = LANERCNN_SERVER_BIN;
      argv.push_back(bin.data());
      std::vector<std::string> copy = args;
      for (std::string& a : copy) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(bin.c_str(), argv.data());
      _exit(127);
    }
  }
  ~ServerProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  // Waits for the "listening" log line and returns host:port.
  std::string WaitForAddress() {
    const std::regex re("event=listening address=([0-9.]+:[0-9]+)");
    for (int i = 0; i < 12000; ++i) {
      std::smatch m;
      const std::string log = Slurp(log_);
      if (std::regex_search(log, m, re)) return m[1];
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        ADD_FAILURE() << "server exited early:\n" << log;
        return "";
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ADD_FAILURE() << "server never listened:\n" << Slurp(log_);
    return "";
  }
  int Signal(int sig) { return kill(pid_, sig); }
  int Wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    exited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string Log() const { return Slurp(log_); }

 private:
  std::filesystem::path log_;
  pid_t pid_ = -1;
  bool exited_ = false;
};

}  // namespace lanercnn::testing

#endif  // LANERCNN_TESTS_E2E_PROCESS_SUPPORT_H_
