// Command server over a real Unix socket in a temporary directory: socket mode and group,
// request/reply lines, validation, limits, and the peer-credential check (allowed and refused,
// through the kernel's SO_PEERCRED with a child process of another uid, and through an injected
// credential reader).
#include <grp.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cablecue/daemon/command_server.hpp"

namespace cablecue::daemon {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

constexpr uid_t kNobody = 65534;

class RecordingHandler final : public CommandHandler {
 public:
  CommandReply handle(const CommandRequest& request, const PeerCredentials& peer) override {
    std::lock_guard lock(mutex);
    requests.push_back(request);
    peers.push_back(peer);
    if (request.kind == CommandKind::kStatus)
      return CommandReply::success({{"state", "holding"}, {"cycles", 42}});
    if (request.kind == CommandKind::kStart) return CommandReply::failure("not enabled");
    return CommandReply::success();
  }
  std::size_t count() {
    std::lock_guard lock(mutex);
    return requests.size();
  }
  CommandRequest last() {
    std::lock_guard lock(mutex);
    return requests.back();
  }
  std::mutex mutex;
  std::vector<CommandRequest> requests;
  std::vector<PeerCredentials> peers;
};

int connect_to(const fs::path& path) {
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof(a.sun_path) - 1);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    close(fd);
    return -1;
  }
  timeval tv{3, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  return fd;
}

void send_text(int fd, const std::string& text) {
  ASSERT_EQ(send(fd, text.data(), text.size(), MSG_NOSIGNAL), static_cast<ssize_t>(text.size()));
}

// Reads one line; "" on end of stream or timeout.
std::string read_line(int fd) {
  std::string line;
  char c;
  while (recv(fd, &c, 1, 0) == 1) {
    if (c == '\n') return line;
    line += c;
  }
  return line;
}

bool at_end_of_stream(int fd) {
  char c;
  return recv(fd, &c, 1, 0) == 0;
}

class CommandServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/cablecue-cmd-XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    chmod(dir_.c_str(), 0755);  // so a child of another uid can reach the socket
    settings_.socket_path = dir_ / "cablecued.sock";
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::unique_ptr<CommandServer> start(CredentialReader reader = read_peer_credentials) {
    auto server = std::make_unique<CommandServer>(settings_, handler_, std::move(reader));
    std::string error;
    EXPECT_TRUE(server->start(error)) << error;
    return server;
  }
  std::string request(const std::string& line) {
    const int fd = connect_to(settings_.socket_path);
    EXPECT_GE(fd, 0);
    // A refused peer may be disconnected before it sends: the reply is still there to read.
    const std::string text = line + "\n";
    [[maybe_unused]] const ssize_t n = send(fd, text.data(), text.size(), MSG_NOSIGNAL);
    const std::string reply = read_line(fd);
    close(fd);
    return reply;
  }

  fs::path dir_;
  CommandServerSettings settings_;
  RecordingHandler handler_;
};

TEST_F(CommandServerTest, CreatesTheSocketWithMode0660AndTheConfiguredGroup) {
  struct group* g = geteuid() == 0 ? getgrnam("nogroup") : nullptr;
  const gid_t gid = g != nullptr ? g->gr_gid : getegid();
  settings_.socket_group = g != nullptr ? "nogroup" : std::to_string(gid);
  const mode_t old_umask = umask(0);  // a permissive umask must not widen the mode
  auto server = start();
  umask(old_umask);
  struct stat st {};
  ASSERT_EQ(lstat(settings_.socket_path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 07777, 0660u);
  EXPECT_EQ(st.st_gid, gid);
  server->stop();
  EXPECT_FALSE(fs::exists(settings_.socket_path));  // removed on stop
}

TEST_F(CommandServerTest, AnswersOneJsonLinePerRequest) {
  auto server = start();
  EXPECT_EQ(request(R"({"command":"status"})"),
            R"({"command":"status","cycles":42,"ok":true,"state":"holding"})");
  EXPECT_EQ(request(R"({"command":"start"})"),
            R"({"command":"start","error":"not enabled","ok":false})");
  EXPECT_EQ(request(R"({"command":"set-weights","output_weight":[1,2,3,4,5,6]})"),
            R"({"command":"set-weights","ok":true})");
  ASSERT_EQ(handler_.count(), 3u);
  EXPECT_EQ(handler_.requests[2].kind, CommandKind::kSetWeights);
  EXPECT_EQ(handler_.requests[2].weights.values.output(5), 6.0);
  EXPECT_EQ(handler_.peers[0].uid, geteuid());
  EXPECT_EQ(handler_.peers[0].pid, getpid());
}

TEST_F(CommandServerTest, KeepsTheConnectionAfterAnInvalidRequestAndHandlesPipelinedLines) {
  auto server = start();
  const int fd = connect_to(settings_.socket_path);
  ASSERT_GE(fd, 0);
  send_text(fd, "{\"command\":\"fly\"}\n{\"command\":\"enable\"}\r\n\n{\"command\":\"stop\"}\n");
  EXPECT_EQ(
      read_line(fd),
      R"({"error":"unknown command 'fly'; expected one of: status, enable, start, stop, park, fault-reset, reload, set-weights, inject, home, disable, quick-stop, sdo-read, sdo-write, nmt","ok":false})");
  EXPECT_EQ(read_line(fd), R"({"command":"enable","ok":true})");
  EXPECT_EQ(read_line(fd), R"({"command":"stop","ok":true})");
  // A request split over several writes.
  send_text(fd, "{\"command\":");
  std::this_thread::sleep_for(20ms);
  send_text(fd, "\"park\"}\n");
  EXPECT_EQ(read_line(fd), R"({"command":"park","ok":true})");
  close(fd);
  EXPECT_EQ(handler_.count(), 3u);  // the invalid one never reached the handler
  EXPECT_EQ(server->counters().invalid_requests, 1u);
  EXPECT_EQ(server->counters().requests, 4u);
  const nlohmann::json j = server->counters();
  EXPECT_EQ(j["invalid_requests"], 1);
  EXPECT_EQ(j["connections"], 1);
}

TEST_F(CommandServerTest, RefusesOversizedRequestsAndCloses) {
  settings_.max_request_bytes = 256;
  auto server = start();
  const int fd = connect_to(settings_.socket_path);
  ASSERT_GE(fd, 0);
  send_text(fd, std::string(1000, ' '));  // no newline yet, already too long
  EXPECT_EQ(read_line(fd), R"({"error":"request larger than 256 bytes","ok":false})");
  EXPECT_TRUE(at_end_of_stream(fd));
  close(fd);
  EXPECT_EQ(server->counters().oversized_requests, 1u);
  EXPECT_EQ(handler_.count(), 0u);
}

TEST_F(CommandServerTest, InjectedCredentialsAreCheckedAgainstThePolicy) {
  settings_.policy.allowed_uids = {1000};
  settings_.policy.allowed_gids = {2000};
  PeerCredentials fake;
  CredentialReader reader = [&](int, PeerCredentials& out) {
    out = fake;
    return true;
  };
  auto server = start(reader);
  fake = {123, 1234, 1234, {}};  // neither listed nor root
  EXPECT_EQ(request(R"({"command":"status"})"),
            R"({"error":"permission denied: uid 1234 may not use the command socket","ok":false})");
  EXPECT_EQ(handler_.count(), 0u);
  EXPECT_EQ(server->counters().refused_peers, 1u);
  fake = {123, 1000, 1234, {}};  // a listed user
  EXPECT_NE(request(R"({"command":"status"})").find(R"("ok":true)"), std::string::npos);
  fake = {123, 1234, 1234, {5, 2000}};  // member of a listed group
  EXPECT_NE(request(R"({"command":"status"})").find(R"("ok":true)"), std::string::npos);
  fake = {123, 0, 0, {}};  // root
  EXPECT_NE(request(R"({"command":"status"})").find(R"("ok":true)"), std::string::npos);
  EXPECT_EQ(handler_.count(), 3u);
  EXPECT_EQ(server->counters().refused_peers, 1u);
}

// Runs `connect_and_ask` in a child process as uid/gid `id` (root only) and returns what the
// child saw: the reply line, or "connect: <errno text>".
std::string ask_as(uid_t id, const fs::path& socket_path) {
  int pipe_fd[2];
  if (pipe(pipe_fd) != 0) return "pipe";
  const pid_t child = fork();
  if (child == 0) {
    close(pipe_fd[0]);
    std::string out;
    if (setgroups(0, nullptr) != 0 || setgid(id) != 0 || setuid(id) != 0) {
      out = "setuid failed";
    } else {
      const int fd = connect_to(socket_path);
      if (fd < 0) {
        out = std::string("connect: ") + std::strerror(errno);
      } else {
        const char req[] = "{\"command\":\"status\"}\n";
        send(fd, req, sizeof(req) - 1, MSG_NOSIGNAL);
        out = read_line(fd);
      }
    }
    [[maybe_unused]] auto w = write(pipe_fd[1], out.data(), out.size());
    _exit(0);
  }
  close(pipe_fd[1]);
  std::string result;
  char buffer[512];
  for (ssize_t n; (n = read(pipe_fd[0], buffer, sizeof(buffer))) > 0;)
    result.append(buffer, static_cast<std::size_t>(n));
  close(pipe_fd[0]);
  int status = 0;
  waitpid(child, &status, 0);
  return result;
}

TEST_F(CommandServerTest, TheKernelsPeerCredentialsRefuseAUserOffTheAllowList) {
  auto server = start();
  if (geteuid() == 0) {
    // The socket's mode already keeps others out...
    EXPECT_EQ(ask_as(kNobody, settings_.socket_path), "connect: Permission denied");
    // ...and with the file opened up by mistake the credential check still refuses.
    chmod(settings_.socket_path.c_str(), 0666);
    EXPECT_EQ(
        ask_as(kNobody, settings_.socket_path),
        R"({"error":"permission denied: uid 65534 may not use the command socket","ok":false})");
    EXPECT_EQ(server->counters().refused_peers, 1u);
    server->stop();
    settings_.policy.allowed_uids = {kNobody};
    server = start();
    chmod(settings_.socket_path.c_str(), 0666);
    EXPECT_EQ(ask_as(kNobody, settings_.socket_path),
              R"({"command":"status","cycles":42,"ok":true,"state":"holding"})");
    ASSERT_EQ(handler_.count(), 1u);
    EXPECT_EQ(handler_.peers[0].uid, kNobody);
  } else {
    // Not root: this process itself is not on the (empty) allow-list.
    EXPECT_EQ(request(R"({"command":"status"})"),
              R"({"error":"permission denied: uid )" + std::to_string(geteuid()) +
                  R"( may not use the command socket","ok":false})");
    server->stop();
    settings_.policy.allowed_uids = {geteuid()};
    server = start();
    EXPECT_NE(request(R"({"command":"status"})").find(R"("ok":true)"), std::string::npos);
  }
}

TEST_F(CommandServerTest, RefusesClientsAboveTheLimitAndDropsIdleOnes) {
  settings_.max_clients = 1;
  settings_.client_idle_timeout_s = 0.3;
  auto server = start();
  const int first = connect_to(settings_.socket_path);
  ASSERT_GE(first, 0);
  send_text(first, "{\"command\":\"enable\"}\n");
  ASSERT_EQ(read_line(first), R"({"command":"enable","ok":true})");
  const int second = connect_to(settings_.socket_path);
  ASSERT_GE(second, 0);
  EXPECT_EQ(read_line(second), R"({"error":"too many clients","ok":false})");
  close(second);
  // The first, idle, is disconnected after the timeout.
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(at_end_of_stream(first));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2500ms);
  close(first);
  EXPECT_EQ(server->counters().refused_busy, 1u);
  EXPECT_EQ(server->counters().idle_disconnects, 1u);
}

TEST_F(CommandServerTest, ReplacesAStaleSocketButNotOneInUseNorOtherFiles) {
  {  // a socket file left behind by a crashed daemon
    const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, settings_.socket_path.c_str(), sizeof(a.sun_path) - 1);
    ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    close(fd);
  }
  auto server = start();
  ASSERT_TRUE(server->running());
  CommandServer second(settings_, handler_);
  std::string error;
  EXPECT_FALSE(second.start(error));
  EXPECT_EQ(error, settings_.socket_path.string() +
                       ": in use by another process (is the daemon already running?)");
  server->stop();
  std::ofstream(settings_.socket_path) << "not a socket";
  EXPECT_FALSE(second.start(error));
  EXPECT_EQ(error, settings_.socket_path.string() + ": exists and is not a socket");
  EXPECT_TRUE(fs::exists(settings_.socket_path));
}

struct Run {
  int status;
  std::string out;
};

Run run(const std::string& args) {
  const std::string cmd = std::string(CABLECUECTL_EXE) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  Run r{-1, {}};
  char buffer[512];
  for (std::size_t n; (n = fread(buffer, 1, sizeof(buffer), p)) > 0;) r.out.append(buffer, n);
  const int status = pclose(p);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST_F(CommandServerTest, CablecuectlTalksToTheServer) {
  auto server = start();
  const std::string socket = "--socket " + settings_.socket_path.string() + " ";
  auto r = run(socket + "status");
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out, "cycles: 42\nstate: holding\n");
  r = run(socket + "--json status");
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out, "{\"command\":\"status\",\"cycles\":42,\"ok\":true,\"state\":\"holding\"}\n");
  r = run(socket + "start");
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.out, "cablecuectl: start: not enabled\n");
  r = run(socket + "fault-reset");
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out, "fault-reset: ok\n");
  r = run(socket + "set-weights --output-weight 1,1,1,50,50,50 --input-weight 1,1,1,1,1,1,1,0.5");
  EXPECT_EQ(r.status, 0) << r.out;
  ASSERT_EQ(handler_.count(), 5u);
  const CommandRequest weights_request = handler_.last();
  const auto& w = weights_request.weights;
  EXPECT_EQ(w.given, control::CostWeightsUpdate::kOutput | control::CostWeightsUpdate::kInput);
  EXPECT_EQ(w.values.output(3), 50.0);
  EXPECT_EQ(w.values.input(7), 0.5);
  // Refused locally, before anything is sent.
  r = run(socket + "set-weights --output-weight 1,1,1,-1,1,1");
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.out, "cablecuectl: key 'output_weight[3]': expected a number >= 0, got -1.0\n");
  EXPECT_EQ(handler_.count(), 5u);
  // The global options after the command too; quick-stop reaches the daemon.
  r = run("status --json " + socket);
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(r.out, "{\"command\":\"status\",\"cycles\":42,\"ok\":true,\"state\":\"holding\"}\n");
  r = run(socket + "quick-stop");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(handler_.last().kind, CommandKind::kQuickStop);
  // Usage errors are 2, before anything is sent.
  const std::size_t sent = handler_.count();
  r = run(socket + "fly");
  EXPECT_EQ(r.status, 2) << r.out;
  r = run(socket + "status --interval 0");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_EQ(handler_.count(), sent);
  // --watch repeats the report until interrupted.
  {
    const std::string cmd = "timeout --preserve-status -s INT 0.5 " + std::string(CABLECUECTL_EXE) + " " + socket +
                            "status --watch --interval 0.1 >/dev/null 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0);  // interrupted by Ctrl-C: exits 0
  }
  EXPECT_GE(handler_.count(), sent + 3);
  server->stop();
  // Not reachable: 3.
  r = run(socket + "status");
  EXPECT_EQ(r.status, 3);
  EXPECT_EQ(r.out, "cablecuectl: cannot connect to " + settings_.socket_path.string() +
                       ": No such file or directory (is cablecued running?)\n");
}

TEST(CommandServerSettings, RefusesWorldAccessibleModesAndBadLimits) {
  CommandServerSettings s;
  EXPECT_TRUE(validate(s).empty());
  s.socket_mode = 0666;
  EXPECT_EQ(validate(s),
            "socket_mode: expected a mode without access for others (e.g. 0660), got 0666");
  s = {};
  s.socket_path = "/tmp/" + std::string(200, 'x');
  EXPECT_EQ(validate(s), "socket_path: expected at most 107 characters, got 205");
  s = {};
  s.max_clients = 0;
  EXPECT_EQ(validate(s), "max_clients: expected 1 ... 64, got 0");
  s = {};
  s.socket_group = "no-such-group-cablecue";
  s.socket_path = "/tmp/cablecue-unused.sock";
  RecordingHandler h;
  CommandServer server(s, h);
  std::string error;
  EXPECT_FALSE(server.start(error));
  EXPECT_EQ(error, "socket_group: no group 'no-such-group-cablecue'");
}

TEST(PeerCredentialPolicy, AllowsRootListedUsersAndGroupMembersOnly) {
  PeerCredentialPolicy p;
  EXPECT_TRUE(p.allows({1, 0, 0, {}}));
  EXPECT_FALSE(p.allows({1, 1000, 1000, {}}));
  p.allowed_uids = {1000};
  p.allowed_gids = {3000};
  EXPECT_TRUE(p.allows({1, 1000, 1, {}}));
  EXPECT_TRUE(p.allows({1, 5, 3000, {}}));
  EXPECT_TRUE(p.allows({1, 5, 5, {7, 3000}}));
  EXPECT_FALSE(p.allows({1, 5, 5, {7, 8}}));
  p.allow_root = false;
  EXPECT_FALSE(p.allows({1, 0, 0, {}}));
}

}  // namespace
}  // namespace cablecue::daemon
