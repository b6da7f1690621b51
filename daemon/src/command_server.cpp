#include "cablecue/daemon/command_server.hpp"

#include <grp.h>
#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <exception>

#include <spdlog/spdlog.h>

#include "cablecue/platform/clock.hpp"

namespace cablecue::daemon {

namespace {

constexpr std::size_t kMaxPendingReply = 1 << 20;

void bump(std::atomic<std::uint64_t>& c) {
  c.fetch_add(1, std::memory_order_relaxed);
}

bool resolve_group(const std::string& name, gid_t& gid) {
  if (!name.empty() && name.size() <= 9 &&
      std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    gid = static_cast<gid_t>(std::stoul(name));
    return true;
  }
  group g{};
  group* found = nullptr;
  std::vector<char> buffer(16384);
  if (getgrnam_r(name.c_str(), &g, buffer.data(), buffer.size(), &found) != 0 || !found)
    return false;
  gid = g.gr_gid;
  return true;
}

sockaddr_un socket_address(const std::filesystem::path& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof(a.sun_path) - 1);
  return a;
}

// Best effort, for a peer about to be disconnected.
void send_line_now(int fd, const std::string& line) {
  const std::string text = line + "\n";
  [[maybe_unused]] const ssize_t n =
      send(fd, text.data(), text.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
}

/// The journal line of a valid request other than status: one per request, after its outcome.
void journal(const CommandRequest& request, const PeerCredentials& peer, const CommandReply& reply,
             bool refused_for_role) {
  nlohmann::json arguments = command_request_json(request);
  arguments.erase("command");
  const std::string shown = arguments.empty() ? std::string() : " " + arguments.dump();
  const std::string outcome = reply.ok           ? std::string("accepted")
                              : refused_for_role ? "refused for its role: " + reply.error
                                                 : "refused: " + reply.error;
  // Engineers' and test benches' commands change the drives or the controller: warnings.
  const bool notable = !reply.ok || required_role(request.kind) == CommandRole::kEngineer ||
                       required_role(request.kind) == CommandRole::kTestBench;
  spdlog::log(notable ? spdlog::level::warn : spdlog::level::info,
              "command {}{} from uid {} pid {}: {}", to_string(request.kind), shown, peer.uid,
              peer.pid, outcome);
}

}  // namespace

bool read_peer_credentials(int fd, PeerCredentials& out) {
  ucred cred{};
  socklen_t len = sizeof(cred);
  if (getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0 || len != sizeof(cred))
    return false;
  out.pid = cred.pid;
  out.uid = cred.uid;
  out.gid = cred.gid;
  out.groups.clear();
#ifdef SO_PEERGROUPS
  std::vector<gid_t> groups(64);
  socklen_t bytes = static_cast<socklen_t>(groups.size() * sizeof(gid_t));
  if (getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &bytes) != 0 && errno == ERANGE) {
    groups.resize(bytes / sizeof(gid_t));
    bytes = static_cast<socklen_t>(groups.size() * sizeof(gid_t));
    if (getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &bytes) != 0) bytes = 0;
  }
  groups.resize(bytes / sizeof(gid_t));
  out.groups = std::move(groups);
#endif
  return true;
}

void to_json(nlohmann::json& j, const CommandServerCounters& c) {
  j = {{"connections", c.connections},
       {"refused_peers", c.refused_peers},
       {"refused_busy", c.refused_busy},
       {"refused_role", c.refused_role},
       {"requests", c.requests},
       {"invalid_requests", c.invalid_requests},
       {"oversized_requests", c.oversized_requests},
       {"idle_disconnects", c.idle_disconnects}};
}

CommandServer::CommandServer(CommandServerSettings settings, CommandHandler& handler,
                             CredentialReader reader)
    : settings_(std::move(settings)), handler_(handler), reader_(std::move(reader)) {}

CommandServer::~CommandServer() {
  stop();
}

bool CommandServer::start(std::string& error) {
  if (running()) {
    error = "command server already running";
    return false;
  }
  error = validate(settings_);
  if (!error.empty()) return false;
  const std::string path = settings_.socket_path.string();
  gid_t gid = 0;
  if (!settings_.socket_group.empty() && !resolve_group(settings_.socket_group, gid)) {
    error = "socket_group: no group '" + settings_.socket_group + "'";
    return false;
  }
  const sockaddr_un address = socket_address(settings_.socket_path);
  auto fail = [&](const std::string& what, bool remove_file) {
    error = path + ": " + what + ": " + std::strerror(errno);
    if (listen_fd_ >= 0) close(listen_fd_);
    if (wake_fd_ >= 0) close(wake_fd_);
    listen_fd_ = wake_fd_ = -1;
    if (remove_file) unlink(path.c_str());
    return false;
  };

  struct stat st {};
  if (lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) {
      error = path + ": exists and is not a socket";
      return false;
    }
    const int probe = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const bool in_use = probe >= 0 && connect(probe, reinterpret_cast<const sockaddr*>(&address),
                                              sizeof(address)) == 0;
    if (probe >= 0) close(probe);
    if (in_use) {
      error = path + ": in use by another process (is the daemon already running?)";
      return false;
    }
    unlink(path.c_str());
  }

  listen_fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) return fail("socket", false);
  // On Linux the socket file takes the mode of the socket inode at bind (less the umask): set
  // it before bind so the file is never more open than configured, then exactly after.
  fchmod(listen_fd_, static_cast<mode_t>(settings_.socket_mode));
  if (bind(listen_fd_, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0)
    return fail("bind", false);
  if (chmod(path.c_str(), static_cast<mode_t>(settings_.socket_mode)) != 0)
    return fail("chmod", true);
  if (!settings_.socket_group.empty() && chown(path.c_str(), static_cast<uid_t>(-1), gid) != 0)
    return fail("chown to group " + settings_.socket_group, true);
  if (listen(listen_fd_, 16) != 0) return fail("listen", true);
  wake_fd_ = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wake_fd_ < 0) return fail("eventfd", true);
  thread_ = std::thread([this] { run(); });
  pthread_setname_np(thread_.native_handle(), "cc-command");
  return true;
}

void CommandServer::stop() {
  if (thread_.joinable()) {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t w = write(wake_fd_, &one, sizeof(one));
    thread_.join();
  }
  for (auto& c : clients_)
    if (c.fd >= 0) close(c.fd);
  clients_.clear();
  if (listen_fd_ >= 0) {
    close(listen_fd_);
    unlink(settings_.socket_path.c_str());
  }
  if (wake_fd_ >= 0) close(wake_fd_);
  listen_fd_ = wake_fd_ = -1;
}

void CommandServer::run() {
  std::vector<pollfd> fds;
  const auto idle_ns = static_cast<std::int64_t>(settings_.client_idle_timeout_s * 1e9);
  for (;;) {
    fds.clear();
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({listen_fd_, POLLIN, 0});
    for (const auto& c : clients_) {
      short events = c.closing ? 0 : POLLIN;
      if (!c.out.empty()) events = static_cast<short>(events | POLLOUT);
      fds.push_back({c.fd, events, 0});
    }
    const int r = poll(fds.data(), fds.size(), 500);
    if (r < 0 && errno != EINTR) return;
    if (fds[0].revents != 0) return;
    for (std::size_t i = 0; i < clients_.size(); ++i) {
      Client& c = clients_[i];
      const short ev = fds[i + 2].revents;
      if ((ev & (POLLIN | POLLHUP | POLLERR)) != 0) read_client(c);
      if (c.fd >= 0 && !c.out.empty()) write_client(c);
      if (c.fd >= 0 && c.closing && c.out.empty()) {
        close(c.fd);
        c.fd = -1;
      }
      if (c.fd >= 0 && platform::monotonic_ns() - c.last_active_ns > idle_ns) {
        bump(idle_disconnects_);
        close(c.fd);
        c.fd = -1;
      }
    }
    std::erase_if(clients_, [](const Client& c) { return c.fd < 0; });
    if ((fds[1].revents & POLLIN) != 0) accept_clients();
  }
}

void CommandServer::accept_clients() {
  for (;;) {
    const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;  // EAGAIN, or an error the next poll reports again
    PeerCredentials peer;
    if (!reader_(fd, peer) || !settings_.policy.allows(peer)) {
      bump(refused_peers_);
      send_line_now(fd,
                    format_command_reply(
                        CommandReply::failure("permission denied: uid " + std::to_string(peer.uid) +
                                              " may not use the command socket"),
                        nullptr));
      close(fd);
      continue;
    }
    if (clients_.size() >= static_cast<std::size_t>(settings_.max_clients)) {
      bump(refused_busy_);
      send_line_now(fd, format_command_reply(CommandReply::failure("too many clients"), nullptr));
      close(fd);
      continue;
    }
    bump(connections_);
    Client c;
    c.fd = fd;
    c.roles = roles_of(settings_, peer);
    c.peer = std::move(peer);
    c.last_active_ns = platform::monotonic_ns();
    clients_.push_back(std::move(c));
  }
}

void CommandServer::read_client(Client& c) {
  char buffer[4096];
  for (;;) {
    const ssize_t n = recv(c.fd, buffer, sizeof(buffer), MSG_DONTWAIT);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    if (n <= 0) {  // end of stream or error: answer what is complete, then close
      c.closing = true;
      break;
    }
    c.last_active_ns = platform::monotonic_ns();
    c.in.append(buffer, static_cast<std::size_t>(n));
    // Lines are handled as they complete; a line over the limit ends the connection.
    std::size_t start = 0;
    for (std::size_t nl;
         !c.closing && c.fd >= 0 && (nl = c.in.find('\n', start)) != std::string::npos;
         start = nl + 1) {
      std::string_view line(c.in.data() + start, nl - start);
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      if (line.size() > settings_.max_request_bytes) {
        bump(oversized_requests_);
        queue_reply(c,
                    CommandReply::failure("request larger than " +
                                          std::to_string(settings_.max_request_bytes) + " bytes"),
                    nullptr);
        c.closing = true;
        break;
      }
      if (!line.empty()) handle_line(c, line);
    }
    c.in.erase(0, std::min(start, c.in.size()));
    if (!c.closing && c.in.size() > settings_.max_request_bytes) {
      bump(oversized_requests_);
      queue_reply(c,
                  CommandReply::failure("request larger than " +
                                        std::to_string(settings_.max_request_bytes) + " bytes"),
                  nullptr);
      c.closing = true;
    }
    if (c.closing) break;
  }
}

void CommandServer::handle_line(Client& c, std::string_view line) {
  bump(requests_);
  CommandRequest request;
  std::string error;
  if (!parse_command_request(line, request, error)) {
    bump(invalid_requests_);
    queue_reply(c, CommandReply::failure(error), nullptr);
    return;
  }
  const CommandRole needed = required_role(request.kind);
  const bool allowed = c.roles.has(needed);
  CommandReply reply;
  if (!allowed) {
    bump(refused_role_);
    reply = CommandReply::failure(std::string(to_string(request.kind)) + " refused: needs the " +
                                  to_string(needed) + " role (uid " + std::to_string(c.peer.uid) +
                                  " has " + c.roles.names() + ")");
  } else {
    try {
      reply = handler_.handle(request, c.peer);
    } catch (const std::exception& e) {
      reply = CommandReply::failure(std::string("internal error: ") + e.what());
    }
  }
  if (request.kind != CommandKind::kStatus) journal(request, c.peer, reply, !allowed);
  queue_reply(c, reply, &request.kind);
}

void CommandServer::queue_reply(Client& c, const CommandReply& reply, const CommandKind* kind) {
  c.out += format_command_reply(reply, kind);
  c.out += '\n';
  if (c.out.size() > kMaxPendingReply) {  // a client that does not read its replies
    close(c.fd);
    c.fd = -1;
    c.out.clear();
  }
}

void CommandServer::write_client(Client& c) {
  while (!c.out.empty()) {
    const ssize_t n = send(c.fd, c.out.data(), c.out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return;
    if (n <= 0) {
      close(c.fd);
      c.fd = -1;
      c.out.clear();
      return;
    }
    c.out.erase(0, static_cast<std::size_t>(n));
  }
}

CommandServerCounters CommandServer::counters() const noexcept {
  constexpr auto r = std::memory_order_relaxed;
  CommandServerCounters c;
  c.connections = connections_.load(r);
  c.refused_peers = refused_peers_.load(r);
  c.refused_busy = refused_busy_.load(r);
  c.refused_role = refused_role_.load(r);
  c.requests = requests_.load(r);
  c.invalid_requests = invalid_requests_.load(r);
  c.oversized_requests = oversized_requests_.load(r);
  c.idle_disconnects = idle_disconnects_.load(r);
  return c;
}

}  // namespace cablecue::daemon
