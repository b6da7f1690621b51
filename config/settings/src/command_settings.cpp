#include "cablecue/config/command_settings.hpp"

#include <sys/un.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace cablecue::config {

namespace {

/// The peer's uid is in `uids`, or its primary or a supplementary group in `gids`.
bool listed(const std::vector<uid_t>& uids, const std::vector<gid_t>& gids,
            const PeerCredentials& peer) {
  if (std::find(uids.begin(), uids.end(), peer.uid) != uids.end()) return true;
  auto in_gids = [&](gid_t g) { return std::find(gids.begin(), gids.end(), g) != gids.end(); };
  return in_gids(peer.gid) || std::any_of(peer.groups.begin(), peer.groups.end(), in_gids);
}

}  // namespace

bool PeerCredentialPolicy::allows(const PeerCredentials& peer) const {
  if (allow_root && peer.uid == 0) return true;
  return listed(allowed_uids, allowed_gids, peer);
}

const char* to_string(CommandRole role) {
  switch (role) {
    case CommandRole::kObserver:
      return "observer";
    case CommandRole::kOperator:
      return "operator";
    case CommandRole::kEngineer:
      return "engineer";
    case CommandRole::kTestBench:
      return "test_bench";
  }
  return "?";
}

std::string RoleSet::names() const {
  std::string text;
  for (int i = 0; i < kCommandRoleCount; ++i) {
    const auto role = static_cast<CommandRole>(i);
    if (!has(role)) continue;
    if (!text.empty()) text += ", ";
    text += to_string(role);
  }
  return text.empty() ? "no role" : text;
}

bool RoleGrant::matches(const PeerCredentials& peer) const {
  return listed(uids, gids, peer);
}

RoleSet roles_of(const CommandServerSettings& settings, const PeerCredentials& peer) {
  if (!settings.roles.configured || (settings.policy.allow_root && peer.uid == 0))
    return RoleSet::all();
  RoleSet roles;
  roles.add(CommandRole::kObserver);
  for (int i = 0; i < kCommandRoleCount; ++i) {
    const auto role = static_cast<CommandRole>(i);
    if (settings.roles[role].matches(peer)) roles.add(role);
  }
  return roles;
}

std::string validate(const CommandServerSettings& s) {
  if (s.socket_path.empty()) return "socket_path: expected a path";
  if (s.socket_path.native().size() >= sizeof(sockaddr_un::sun_path))
    return "socket_path: expected at most " + std::to_string(sizeof(sockaddr_un::sun_path) - 1) +
           " characters, got " + std::to_string(s.socket_path.native().size());
  if (s.socket_mode > 0777 || (s.socket_mode & 0007) != 0) {
    char mode[16];
    std::snprintf(mode, sizeof(mode), "%04o", s.socket_mode);
    return std::string("socket_mode: expected a mode without access for others (e.g. 0660), got ") +
           mode;
  }
  if (s.max_request_bytes < 64 || s.max_request_bytes > (1u << 20))
    return "max_request_bytes: expected 64 ... 1048576, got " + std::to_string(s.max_request_bytes);
  if (s.max_clients < 1 || s.max_clients > 64)
    return "max_clients: expected 1 ... 64, got " + std::to_string(s.max_clients);
  if (!(std::isfinite(s.client_idle_timeout_s) && s.client_idle_timeout_s > 0.0))
    return "client_idle_timeout_s: expected a finite number > 0";
  return {};
}

}  // namespace cablecue::config
