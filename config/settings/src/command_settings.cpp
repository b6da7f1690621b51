#include "cablecue/config/command_settings.hpp"

#include <sys/un.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace cablecue::config {

bool PeerCredentialPolicy::allows(const PeerCredentials& peer) const {
  if (allow_root && peer.uid == 0) return true;
  if (std::find(allowed_uids.begin(), allowed_uids.end(), peer.uid) != allowed_uids.end())
    return true;
  auto listed = [&](gid_t g) {
    return std::find(allowed_gids.begin(), allowed_gids.end(), g) != allowed_gids.end();
  };
  return listed(peer.gid) || std::any_of(peer.groups.begin(), peer.groups.end(), listed);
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
