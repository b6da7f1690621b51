#pragma once
/// @file
/// Settings of the daemon's operator command socket (config key `daemon.command`): the socket's
/// path, mode and group, who may use it (`PeerCredentialPolicy`, flat keys in `command`) and the
/// server's limits. The command server acts on them (daemon/command_server.hpp); they live in the
/// config layer so that the loader depends on nothing of the daemon.

#include <sys/types.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace cablecue::config {

/// Default path of the command socket (config: `daemon.command.socket_path`).
inline constexpr const char* kDefaultCommandSocket = "/run/cablecue/cablecued.sock";
/// Requests longer than this (bytes, without the newline) are refused by default.
inline constexpr std::size_t kDefaultMaxRequestBytes = 8192;

/// Credentials of a connected peer, as the kernel reports them.
struct PeerCredentials {
  pid_t pid = 0;
  uid_t uid = 0;
  gid_t gid = 0;
  std::vector<gid_t> groups;  ///< supplementary groups (SO_PEERGROUPS)
};

/// Who may use the command socket: root (unless disabled), a listed user, or a member (primary
/// or supplementary) of a listed group.
struct PeerCredentialPolicy {
  bool allow_root = true;           ///< uid 0 always allowed
  std::vector<uid_t> allowed_uids;  ///< users allowed
  std::vector<gid_t> allowed_gids;  ///< groups allowed

  bool allows(const PeerCredentials& peer) const;
};

/// Settings of the command server (config: `daemon.command`).
struct CommandServerSettings {
  std::filesystem::path socket_path = kDefaultCommandSocket;
  std::uint32_t socket_mode = 0660;  ///< never world-accessible (validated)
  std::string socket_group;          ///< group name or number of the socket; empty: unchanged
  PeerCredentialPolicy policy;
  std::size_t max_request_bytes = kDefaultMaxRequestBytes;
  int max_clients = 8;                  ///< further connections are refused with an error
  double client_idle_timeout_s = 60.0;  ///< idle clients are disconnected
  /// `inject` requests (QP failures, stalls: test benches only) are refused unless true.
  bool allow_fault_injection = false;
};

/// Empty when valid, else what is wrong.
std::string validate(const CommandServerSettings& settings);

}  // namespace cablecue::config
