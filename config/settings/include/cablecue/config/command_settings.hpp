#pragma once
/// @file
/// Settings of the daemon's operator command socket (config key `daemon.command`): the socket's
/// path, mode and group, who may use it (`PeerCredentialPolicy`, flat keys in `command`), what
/// each admitted peer may do (`CommandRoles`, `command.roles`) and the server's limits. The command
/// server acts on them (daemon/command_server.hpp); they live in the config layer so that the
/// loader depends on nothing of the daemon.

#include <sys/types.h>

#include <array>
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

/// What a peer admitted by the PeerCredentialPolicy may do (docs/operating.md, "Command roles").
/// No role implies another; every admitted peer is an observer.
enum class CommandRole : std::uint8_t {
  kObserver,   ///< status, quick-stop
  kOperator,   ///< enable, start, stop, park, disable, fault-reset, home
  kEngineer,   ///< reload, set-weights, sdo-read, sdo-write, nmt
  kTestBench,  ///< inject (and daemon.command.allow_fault_injection must be true)
};
inline constexpr int kCommandRoleCount = 4;
/// The config name: "observer", "operator", "engineer", "test_bench".
const char* to_string(CommandRole role);

/// A set of roles.
class RoleSet {
 public:
  constexpr RoleSet() = default;
  static constexpr RoleSet all() {
    RoleSet s;
    s.bits_ = (1u << kCommandRoleCount) - 1u;
    return s;
  }
  [[nodiscard]] constexpr bool has(CommandRole role) const { return (bits_ & bit(role)) != 0; }
  constexpr void add(CommandRole role) { bits_ = static_cast<std::uint8_t>(bits_ | bit(role)); }
  [[nodiscard]] constexpr bool empty() const { return bits_ == 0; }
  constexpr bool operator==(const RoleSet&) const = default;
  /// "observer, operator" in the order of CommandRole; "no role" when empty.
  [[nodiscard]] std::string names() const;

 private:
  static constexpr std::uint8_t bit(CommandRole role) {
    return static_cast<std::uint8_t>(1u << static_cast<unsigned>(role));
  }
  std::uint8_t bits_ = 0;
};

/// Who holds a role (`command.roles.<role>`): listed users and members (primary or
/// supplementary) of listed groups.
struct RoleGrant {
  std::vector<uid_t> uids;
  std::vector<gid_t> gids;

  bool matches(const PeerCredentials& peer) const;
};

/// `command.roles`. Without it (`configured` false) every admitted peer holds every role, as
/// before roles existed; with it, an admitted peer holds observer and the roles granted to its
/// uid or groups, root (when allow_root) every role.
struct CommandRoles {
  bool configured = false;                          ///< `command.roles` is in the file
  std::array<RoleGrant, kCommandRoleCount> grants;  ///< by CommandRole

  RoleGrant& operator[](CommandRole role) { return grants[static_cast<std::size_t>(role)]; }
  const RoleGrant& operator[](CommandRole role) const {
    return grants[static_cast<std::size_t>(role)];
  }
};

/// Settings of the command server (config: `daemon.command`).
struct CommandServerSettings {
  std::filesystem::path socket_path = kDefaultCommandSocket;
  std::uint32_t socket_mode = 0660;  ///< never world-accessible (validated)
  std::string socket_group;          ///< group name or number of the socket; empty: unchanged
  PeerCredentialPolicy policy;
  CommandRoles roles;
  std::size_t max_request_bytes = kDefaultMaxRequestBytes;
  int max_clients = 8;                  ///< further connections are refused with an error
  double client_idle_timeout_s = 60.0;  ///< idle clients are disconnected
  /// `inject` requests (QP failures, stalls: test benches only) are refused unless true.
  bool allow_fault_injection = false;
};

/// The roles of `peer`, which the policy admitted (computed once per connection): every role for
/// root when allow_root, and for everybody without `roles.configured`; else observer and the
/// roles granted to its uid, primary group or supplementary groups.
RoleSet roles_of(const CommandServerSettings& settings, const PeerCredentials& peer);

/// Empty when valid, else what is wrong.
std::string validate(const CommandServerSettings& settings);

}  // namespace cablecue::config
