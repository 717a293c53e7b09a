// lanercnn-server: the LaneRCNN forecasting server (docs/server.md).
//
//   lanercnn-server --store maps.db --weights models/lanercnn_interaction.safetensors
//
// Signals: SIGTERM / SIGINT drain and exit 0; SIGHUP reloads the model (the
// old one keeps serving when the new one fails). Exit codes: 0 after a
// drain, 1 when the server cannot start (missing weights, store, port), 2 for
// a bad command line or config.
#include <pthread.h>
#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <thread>

#include "logging.h"
#include "server.h"
#include "server_flags.h"

int main(int argc, char** argv) {
  using namespace lanercnn::server;
  CommandLine cl = ParseServerCommandLine(argc, argv, std::getenv("LANERCNN_AUTH_TOKEN"));
  if (cl.exit_now) {
    std::fputs(cl.message.c_str(), cl.exit_code == 0 ? stdout : stderr);
    return cl.exit_code;
  }
  if (absl::Status s = SetupLogging(cl.config.log_format, cl.config.log_level); !s.ok()) {
    std::fprintf(stderr, "lanercnn-server: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  // Signals are taken by one thread with sigwait; block them everywhere else
  // (threads started later inherit the mask).
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  StartOptions options;
  options.load_in_background = true;
  auto server = Server::Start(cl.config, options);
  if (!server.ok()) {
    std::fprintf(stderr, "lanercnn-server: %s\n", std::string(server.status().message()).c_str());
    return 1;
  }
  Server& s = **server;
  std::thread signal_thread([&s, signals] {
    while (true) {
      int sig = 0;
      if (sigwait(&signals, &sig) != 0) continue;
      if (sig == SIGHUP) {
        s.Reload();
        continue;
      }
      LogEvent(LogLevel::kInfo, "signal",
               LogFields().Add("signal", sig == SIGTERM ? "SIGTERM" : "SIGINT"));
      s.Drain();
      return;
    }
  });
  if (absl::Status loaded = s.WaitLoaded(); !loaded.ok()) {
    std::fprintf(stderr, "lanercnn-server: %s\n", std::string(loaded.message()).c_str());
    s.Drain();
    pthread_kill(signal_thread.native_handle(), SIGTERM);
    signal_thread.join();
    return 1;
  }
  s.Wait();
  signal_thread.join();
  return 0;
}
