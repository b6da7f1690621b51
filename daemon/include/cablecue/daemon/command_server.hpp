#pragma once
/// @file
/// The operator command socket (docs/architecture.md): a Unix stream socket (mode 0660, group
/// configurable) served on its own thread. Each connecting peer's credentials (SO_PEERCRED) are
/// checked by a `PeerCredentialPolicy` (root always allowed, else an allow-list of uids and
/// gids) before anything is read; a refused peer gets one error reply and is disconnected. An
/// admitted peer's roles (`roles_of`, config `daemon.command.roles`) are computed once at
/// connect. Requests (one JSON line each, command_protocol.hpp) are validated; one the peer's
/// roles do not cover (`required_role`) is refused with a reply naming the role it needs,
/// anything else is handed to the daemon's `CommandHandler` on the server thread, whose reply
/// goes back as one line. Every valid request but status is journalled in one line (spdlog, on
/// the server thread): the command and its arguments, the peer's uid and pid, and the outcome —
/// accepted, refused (the handler's error, e.g. the cycle's refusal) or refused for its role.
///
/// The server never touches the cycle thread: the handler is the daemon's, and must hand
/// commands over without blocking the cycle (e.g. a lock-free queue the cycle polls).

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "cablecue/config/command_settings.hpp"
#include "cablecue/daemon/command_protocol.hpp"

namespace cablecue::daemon {

/// Credentials of a connected peer and who may use the socket (config: `daemon.command`).
using config::PeerCredentialPolicy;
using config::PeerCredentials;
/// What an admitted peer may do (config: `daemon.command.roles`).
using config::roles_of;
using config::RoleSet;

/// Reads the peer's credentials of a connected socket; false when they cannot be read.
using CredentialReader = std::function<bool(int fd, PeerCredentials& out)>;
/// The kernel's view: SO_PEERCRED and SO_PEERGROUPS.
bool read_peer_credentials(int fd, PeerCredentials& out);

/// Settings of the command server (config: `daemon.command`) and their validate().
using config::CommandServerSettings;
using config::validate;

/// The daemon's side: called on the server thread, one request at a time.
class CommandHandler {
 public:
  virtual ~CommandHandler() = default;
  /// Acts on a validated request (for set-weights, `request.weights` holds the new diagonals)
  /// and returns the reply (status: data with the daemon's state, faults, statistics).
  virtual CommandReply handle(const CommandRequest& request, const PeerCredentials& peer) = 0;
};

/// What the server did (snapshot of relaxed atomics).
struct CommandServerCounters {
  std::uint64_t connections = 0;    ///< accepted and allowed
  std::uint64_t refused_peers = 0;  ///< refused by the credential policy
  std::uint64_t refused_busy = 0;   ///< refused above max_clients
  std::uint64_t refused_role = 0;   ///< requests refused: the peer lacks the role they need
  std::uint64_t requests = 0;       ///< lines received
  std::uint64_t invalid_requests = 0;
  std::uint64_t oversized_requests = 0;
  std::uint64_t idle_disconnects = 0;
};

/// For the daemon's status reply.
void to_json(nlohmann::json& j, const CommandServerCounters& c);

class CommandServer {
 public:
  /// `handler` must outlive the server. `reader` replaces SO_PEERCRED (tests).
  CommandServer(CommandServerSettings settings, CommandHandler& handler,
                CredentialReader reader = read_peer_credentials);
  ~CommandServer();
  CommandServer(const CommandServer&) = delete;
  CommandServer& operator=(const CommandServer&) = delete;

  /// Validates the settings, creates the socket (an existing socket file nobody listens on is
  /// replaced; one in use is an error), sets its mode and group, and starts the thread. False
  /// with `error` on failure (nothing left behind).
  bool start(std::string& error);
  /// Closes every connection, joins the thread, removes the socket file. Idempotent.
  void stop();
  bool running() const { return thread_.joinable(); }

  const CommandServerSettings& settings() const { return settings_; }
  CommandServerCounters counters() const noexcept;

 private:
  struct Client {
    int fd = -1;
    PeerCredentials peer;
    RoleSet roles;  // of `peer`, at connect
    std::string in;
    std::string out;
    bool closing = false;  // close once `out` is sent
    std::int64_t last_active_ns = 0;
  };

  void run();
  void accept_clients();
  void read_client(Client& client);
  void write_client(Client& client);
  void handle_line(Client& client, std::string_view line);
  void queue_reply(Client& client, const CommandReply& reply, const CommandKind* kind);

  CommandServerSettings settings_;
  CommandHandler& handler_;
  CredentialReader reader_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;
  std::thread thread_;
  std::vector<Client> clients_;  // server thread only

  std::atomic<std::uint64_t> connections_{0}, refused_peers_{0}, refused_busy_{0}, refused_role_{0},
      requests_{0}, invalid_requests_{0}, oversized_requests_{0}, idle_disconnects_{0};
};

}  // namespace cablecue::daemon
