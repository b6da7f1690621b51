// Command server over a real Unix socket in a temporary directory: socket mode and group,
// request/reply lines, validation, limits, the peer-credential check (allowed and refused,
// through the kernel's SO_PEERCRED with child processes of other uids, and through an injected
// credential reader), the command roles and the journal line of each command.
#include <grp.h>
#include <gtest/gtest.h>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cstdlib>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>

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
  /// The peer of request i, under the lock: the server thread may be pushing the next one.
  PeerCredentials peer(std::size_t i) {
    std::lock_guard lock(mutex);
    return peers.at(i);
  }
  PeerCredentials last_peer() {
    std::lock_guard lock(mutex);
    return peers.back();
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
  EXPECT_EQ(handler_.peer(0).uid, geteuid());
  EXPECT_EQ(handler_.peer(0).pid, getpid());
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

// Sends `request` from a child process as uid/gid `id` (root only) and returns what the child
// saw: the reply line, or "connect: <errno text>".
std::string ask_as(uid_t id, const fs::path& socket_path,
                   const std::string& request = R"({"command":"status"})") {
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
        const std::string line = request + "\n";
        send(fd, line.data(), line.size(), MSG_NOSIGNAL);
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
    EXPECT_EQ(handler_.peer(0).uid, kNobody);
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

// The role table, kind by kind: a new CommandKind fails here until it is given a role.
TEST(CommandRoles, EveryCommandKindNeedsTheDocumentedRole) {
  const std::map<std::string, CommandRole> expected = {
      {"status", CommandRole::kObserver},      {"quick-stop", CommandRole::kObserver},
      {"enable", CommandRole::kOperator},      {"start", CommandRole::kOperator},
      {"stop", CommandRole::kOperator},        {"park", CommandRole::kOperator},
      {"disable", CommandRole::kOperator},     {"fault-reset", CommandRole::kOperator},
      {"home", CommandRole::kOperator},        {"reload", CommandRole::kEngineer},
      {"set-weights", CommandRole::kEngineer}, {"sdo-read", CommandRole::kEngineer},
      {"sdo-write", CommandRole::kEngineer},   {"nmt", CommandRole::kEngineer},
      {"inject", CommandRole::kTestBench}};
  std::set<std::string> seen;
  for (int i = 0; i < kCommandKindCount; ++i) {
    const auto kind = static_cast<CommandKind>(i);
    const std::string name = to_string(kind);
    SCOPED_TRACE(name);
    ASSERT_EQ(command_kind(name), kind);  // a real kind, not the "?" of a gap
    ASSERT_TRUE(expected.contains(name)) << "no role decided for " << name;
    EXPECT_EQ(required_role(kind), expected.at(name));
    seen.insert(name);
  }
  EXPECT_EQ(seen.size(), expected.size());
}

TEST(CommandRoles, AConfiguredPeerHoldsObserverAndItsGrantsRootAndTheDefaultHoldAll) {
  CommandServerSettings s;
  s.policy.allowed_uids = {1000, 1001};
  s.policy.allowed_gids = {3000};
  EXPECT_EQ(roles_of(s, {1, 1000, 1000, {}}), RoleSet::all());  // no roles: as before
  s.roles.configured = true;
  s.roles[CommandRole::kOperator].uids = {1001};
  s.roles[CommandRole::kEngineer].gids = {3000};
  RoleSet observer;
  observer.add(CommandRole::kObserver);
  EXPECT_EQ(roles_of(s, {1, 1000, 1000, {}}), observer);
  EXPECT_EQ(roles_of(s, {1, 1000, 1000, {}}).names(), "observer");
  EXPECT_EQ(roles_of(s, {1, 1001, 1001, {}}).names(), "observer, operator");  // not engineer
  EXPECT_EQ(roles_of(s, {1, 1002, 3000, {}}).names(), "observer, engineer");  // primary group
  EXPECT_EQ(roles_of(s, {1, 1001, 5, {7, 3000}}).names(), "observer, operator, engineer");
  EXPECT_EQ(roles_of(s, {1, 0, 0, {}}), RoleSet::all());
  s.policy.allow_root = false;
  s.roles[CommandRole::kOperator].uids = {0};
  EXPECT_EQ(roles_of(s, {1, 0, 0, {}}).names(), "observer, operator");  // root only as listed
  EXPECT_EQ(RoleSet().names(), "no role");
}

TEST_F(CommandServerTest, ARequestOutsideThePeersRolesIsRefusedNamingTheRole) {
  settings_.policy.allowed_uids = {1000, 1001, 1002, 1003};
  settings_.roles.configured = true;
  settings_.roles[CommandRole::kOperator].uids = {1001};
  settings_.roles[CommandRole::kEngineer].uids = {1002};
  settings_.roles[CommandRole::kTestBench].uids = {1003};
  PeerCredentials fake;
  CredentialReader reader = [&](int, PeerCredentials& out) {
    out = fake;
    return true;
  };
  auto server = start(reader);
  fake = {10, 1000, 1000, {}};  // observer only
  EXPECT_EQ(request(R"({"command":"status"})"),
            R"({"command":"status","cycles":42,"ok":true,"state":"holding"})");
  EXPECT_EQ(
      request(R"({"command":"start"})"),
      R"j({"command":"start","error":"start refused: needs the operator role (uid 1000 has observer)","ok":false})j");
  EXPECT_EQ(request(R"({"command":"quick-stop"})"), R"({"command":"quick-stop","ok":true})");
  EXPECT_EQ(handler_.last().kind, CommandKind::kQuickStop);  // an observer may brake
  fake = {11, 1001, 1001, {}};                               // operator
  EXPECT_EQ(request(R"({"command":"enable"})"), R"({"command":"enable","ok":true})");
  EXPECT_EQ(
      request(R"({"command":"reload"})"),
      R"j({"command":"reload","error":"reload refused: needs the engineer role (uid 1001 has observer, operator)","ok":false})j");
  fake = {12, 1002, 1002, {}};  // engineer: not an operator
  EXPECT_EQ(request(R"({"command":"reload"})"), R"({"command":"reload","ok":true})");
  EXPECT_EQ(handler_.last().kind, CommandKind::kReload);
  EXPECT_EQ(
      request(R"({"command":"park"})"),
      R"j({"command":"park","error":"park refused: needs the operator role (uid 1002 has observer, engineer)","ok":false})j");
  EXPECT_EQ(
      request(R"({"command":"inject","qp_failures":3})"),
      R"j({"command":"inject","error":"inject refused: needs the test_bench role (uid 1002 has observer, engineer)","ok":false})j");
  fake = {13, 1003, 1003, {}};  // test bench
  EXPECT_EQ(request(R"({"command":"inject","qp_failures":3})"),
            R"({"command":"inject","ok":true})");
  EXPECT_EQ(handler_.last().injection.qp_failures, 3u);
  fake = {14, 0, 0, {}};  // root holds every role
  EXPECT_EQ(request(R"({"command":"sdo-read","node":1,"index":24641,"subindex":0})"),
            R"({"command":"sdo-read","ok":true})");
  // Status, quick-stop, enable, reload, inject, sdo-read reached the handler; four did not.
  EXPECT_EQ(handler_.count(), 6u);
  EXPECT_EQ(server->counters().refused_role, 4u);
  const nlohmann::json j = server->counters();
  EXPECT_EQ(j["refused_role"], 4);
}

TEST_F(CommandServerTest, WithoutRolesEveryAdmittedPeerMayDoEverything) {
  settings_.policy.allowed_uids = {1000};
  CredentialReader reader = [](int, PeerCredentials& out) {
    out = {10, 1000, 1000, {}};
    return true;
  };
  auto server = start(reader);
  EXPECT_EQ(request(R"({"command":"reload"})"), R"({"command":"reload","ok":true})");
  EXPECT_EQ(request(R"({"command":"inject","qp_failures":1})"),
            R"({"command":"inject","ok":true})");
  EXPECT_EQ(handler_.count(), 2u);
  EXPECT_EQ(server->counters().refused_role, 0u);
}

// Every message logged, as "level: text".
class CapturingSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::vector<std::string> lines() {
    std::lock_guard lock(mutex_);
    return lines_;
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    lines_.push_back(std::string(spdlog::level::to_string_view(msg.level).data()) + ": " +
                     std::string(msg.payload.data(), msg.payload.size()));
  }
  void flush_() override {}

 private:
  std::vector<std::string> lines_;
};

TEST_F(CommandServerTest, EachCommandButStatusIsJournalledOnceWithPeerAndOutcome) {
  settings_.policy.allowed_uids = {1000};
  settings_.roles.configured = true;
  PeerCredentials fake{4242, 1000, 1000, {}};
  CredentialReader reader = [&](int, PeerCredentials& out) {
    out = fake;
    return true;
  };
  auto sink = std::make_shared<CapturingSink>();
  const auto previous = spdlog::default_logger();
  spdlog::set_default_logger(std::make_shared<spdlog::logger>("test", sink));
  auto server = start(reader);
  request(R"({"command":"status"})");
  request(R"({"command":"start"})");       // refused for its role
  request(R"({"command":"quick-stop"})");  // accepted
  fake = {77, 0, 0, {}};
  request(R"({"command":"start"})");  // the handler refuses it
  request(R"({"command":"inject","qp_failures":2})");
  server->stop();  // joins the server thread: every line is in
  spdlog::set_default_logger(previous);
  EXPECT_EQ(sink->lines(),
            (std::vector<std::string>{
                "warning: command start from uid 1000 pid 4242: refused for its role: start "
                "refused: needs the operator role (uid 1000 has observer)",
                "info: command quick-stop from uid 1000 pid 4242: accepted",
                "warning: command start from uid 0 pid 77: refused: not enabled",
                "warning: command inject {\"qp_failures\":2} from uid 0 pid 77: accepted"}));
}

TEST_F(CommandServerTest, TheKernelsPeerCredentialsCarryTheRolesOfEachUid) {
  if (geteuid() != 0) GTEST_SKIP() << "needs root to run children as other uids";
  constexpr uid_t kOperator = 64001, kEngineer = 64002, kTestBench = 64003;
  settings_.policy.allowed_uids = {kNobody, kOperator, kEngineer, kTestBench};
  settings_.roles.configured = true;
  settings_.roles[CommandRole::kOperator].uids = {kOperator};
  settings_.roles[CommandRole::kEngineer].uids = {kEngineer};
  settings_.roles[CommandRole::kTestBench].uids = {kTestBench};
  auto server = start();
  chmod(settings_.socket_path.c_str(), 0666);  // the roles, not the file mode, decide here
  const fs::path& path = settings_.socket_path;
  EXPECT_EQ(
      ask_as(kNobody, path, R"({"command":"start"})"),
      R"j({"command":"start","error":"start refused: needs the operator role (uid 65534 has observer)","ok":false})j");
  EXPECT_EQ(
      ask_as(kOperator, path, R"({"command":"reload"})"),
      R"j({"command":"reload","error":"reload refused: needs the engineer role (uid 64001 has observer, operator)","ok":false})j");
  EXPECT_EQ(handler_.count(), 0u);
  EXPECT_EQ(ask_as(kEngineer, path, R"({"command":"reload"})"),
            R"({"command":"reload","ok":true})");
  ASSERT_EQ(handler_.count(), 1u);
  EXPECT_EQ(handler_.last().kind, CommandKind::kReload);
  EXPECT_EQ(handler_.last_peer().uid, kEngineer);
  EXPECT_EQ(
      ask_as(kEngineer, path, R"({"command":"inject","qp_failures":1})"),
      R"j({"command":"inject","error":"inject refused: needs the test_bench role (uid 64002 has observer, engineer)","ok":false})j");
  EXPECT_EQ(ask_as(kTestBench, path, R"({"command":"inject","qp_failures":1})"),
            R"({"command":"inject","ok":true})");
  ASSERT_EQ(handler_.count(), 2u);
  EXPECT_EQ(handler_.last().kind, CommandKind::kInject);
  EXPECT_EQ(handler_.last_peer().uid, kTestBench);
  EXPECT_EQ(server->counters().refused_role, 3u);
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
    const std::string cmd = "timeout --preserve-status -s INT 0.5 " + std::string(CABLECUECTL_EXE) +
                            " " + socket + "status --watch --interval 0.1 >/dev/null 2>&1";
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
