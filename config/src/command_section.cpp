// Map `daemon.command` (CommandServerSettings): the socket, who may connect, the roles.
#include "command_section.hpp"

#include <grp.h>
#include <pwd.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cablecue/config/daemon_section.hpp"

namespace cablecue::config {

namespace {

namespace fs = std::filesystem;

// --- Value specs of system values (found by MapReader through argument-dependent lookup) ------

/// A file mode (std::uint32_t): an octal text ("0660", "0o660") or an integer; never
/// world-accessible.
struct SocketMode {};
/// A user name or numeric uid (uid_t), resolved with getpwnam.
struct UserId {};
/// A group name or numeric gid (gid_t), resolved with getgrnam.
struct GroupId {};
/// Empty, or a group name or numeric gid that exists (std::string, kept as written).
struct OptionalGroup {};
/// A unix socket path of 1 … kUnixSocketPathMax bytes (fs::path).
struct SocketPath {};
/// `command.roles` (CommandRoles): a map of role names to {users, groups}.
struct RoleMap {};

std::string describe_value(const std::uint32_t& value, const SocketMode& spec);
std::string describe_value(const fs::path& value, const SocketPath& spec);

bool all_digits(std::string_view text) {
  return !text.empty() &&
         std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
}

/// A numeric id (uid or gid) written in decimal; false when out of range. (id_t)-1 is reserved.
template <class Id>
bool parse_numeric_id(std::string_view text, Id& out) {
  const std::optional<IntegerValue> v = parse_integer(text);
  if (!v || v->negative || v->magnitude >= std::numeric_limits<Id>::max()) {
    return false;
  }
  out = static_cast<Id>(v->magnitude);
  return true;
}

/// getpwnam_r / getgrnam_r with a buffer that grows on ERANGE.
template <class Entry, class Lookup>
bool lookup_name(const std::string& name, Entry& entry, Lookup lookup) {
  std::vector<char> buffer(16384);
  while (true) {
    Entry* found = nullptr;
    const int rc = lookup(name.c_str(), &entry, buffer.data(), buffer.size(), &found);
    if (rc == ERANGE && buffer.size() < (std::size_t{1} << 24)) {
      buffer.resize(buffer.size() * 2);
      continue;
    }
    return rc == 0 && found != nullptr;
  }
}

bool find_user(const std::string& name, uid_t& uid) {
  passwd entry{};
  if (!lookup_name(name, entry, getpwnam_r)) {
    return false;
  }
  uid = entry.pw_uid;
  return true;
}

bool find_group(const std::string& name, gid_t& gid) {
  group entry{};
  if (!lookup_name(name, entry, getgrnam_r)) {
    return false;
  }
  gid = entry.gr_gid;
  return true;
}

std::string octal_mode(std::uint32_t mode) {
  std::array<char, 16> text{};
  std::snprintf(text.data(), text.size(), "%04o", mode);
  return text.data();
}

bool parse_value(const ValueNode& node, std::uint32_t& out, const SocketMode& spec) {
  std::uint64_t mode = 0;
  bool ok = false;
  if (node.is_scalar()) {
    std::string_view text = node.scalar();
    if (text.starts_with("0o")) {
      text.remove_prefix(2);
    }
    const bool octal =
        !text.empty() && (text.front() == '0' || text != node.scalar()) &&
        std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '7'; });
    if (octal && text.size() <= 8) {
      mode = std::stoull(std::string(text), nullptr, 8);
      ok = true;
    } else if (node.is_plain_scalar() && text == node.scalar()) {
      const std::optional<IntegerValue> v = parse_integer(text);
      ok = v && !v->negative;
      mode = ok ? v->magnitude : 0;
    }
  }
  if (!ok) {
    return node.expected(describe_value(out, spec));
  }
  if (mode > 0777) {
    return node.error("expected a file mode of at most 0777, got " + node.found());
  }
  if ((mode & 0007) != 0) {
    return node.error(
        "expected a mode without access for others (mode & 0007 must be 0: the command socket is "
        "never world-accessible), got " +
        octal_mode(static_cast<std::uint32_t>(mode)));
  }
  out = static_cast<std::uint32_t>(mode);
  return true;
}
std::string format_value(const std::uint32_t& value, const SocketMode&) {
  return octal_mode(value);
}
std::string describe_value(const std::uint32_t&, const SocketMode&) {
  return "a file mode (octal like \"0660\", or an integer)";
}

bool parse_value(const ValueNode& node, uid_t& out, const UserId&) {
  if (!node.is_scalar() || node.scalar().empty()) {
    return node.expected("a user name or uid");
  }
  const std::string& text = node.scalar();
  if (all_digits(text)) {
    return parse_numeric_id(text, out) || node.expected("a uid below 4294967295");
  }
  if (!find_user(text, out)) {
    return node.error("expected a user name or uid, got " + node.found() + " (no such user)");
  }
  return true;
}
std::string format_value(const uid_t& value, const UserId&) {
  return std::to_string(value);
}
std::string describe_value(const uid_t&, const UserId&) {
  return "a user name or uid";
}

/// A gid from a group name (getgrnam) or number; false (reported at `node`) when unknown.
bool resolve_group_text(const ValueNode& node, gid_t& gid) {
  const std::string& text = node.scalar();
  if (all_digits(text)) {
    return parse_numeric_id(text, gid) || node.expected("a gid below 4294967295");
  }
  if (!find_group(text, gid)) {
    return node.error("expected a group name or gid, got " + node.found() + " (no such group)");
  }
  return true;
}

bool parse_value(const ValueNode& node, gid_t& out, const GroupId&) {
  // uid_t and gid_t are the same type on Linux: the spec selects the lookup.
  if (!node.is_scalar() || node.scalar().empty()) {
    return node.expected("a group name or gid");
  }
  return resolve_group_text(node, out);
}
std::string format_value(const gid_t& value, const GroupId&) {
  return std::to_string(value);
}
std::string describe_value(const gid_t&, const GroupId&) {
  return "a group name or gid";
}

bool parse_value(const ValueNode& node, std::string& out, const OptionalGroup&) {
  if (!node.is_scalar()) {
    return node.expected("a group name or gid, or \"\" (unchanged)");
  }
  gid_t gid = 0;
  if (!node.scalar().empty() && !resolve_group_text(node, gid)) {
    return false;
  }
  out = node.scalar();
  return true;
}
std::string format_value(const std::string& value, const OptionalGroup&) {
  return value;
}
std::string describe_value(const std::string&, const OptionalGroup&) {
  return "a group name or gid, or \"\" (unchanged)";
}

bool parse_value(const ValueNode& node, fs::path& out, const SocketPath& spec) {
  if (!node.is_scalar()) {
    return node.expected(describe_value(out, spec));
  }
  const std::size_t bytes = node.scalar().size();
  if (bytes == 0 || bytes > kUnixSocketPathMax) {
    return node.error("expected " + describe_value(out, spec) + ", got " + std::to_string(bytes) +
                      " bytes");
  }
  out = node.scalar();
  return true;
}
std::string format_value(const fs::path& value, const SocketPath&) {
  return value.string();
}
std::string describe_value(const fs::path&, const SocketPath&) {
  return "a unix socket path of 1 to " + std::to_string(kUnixSocketPathMax) + " bytes";
}

constexpr std::size_t kMaxAllowedIds = 256;

/// `users` and `groups` of each role in `roles` (absent ones keep, and record, their defaults).
void read_role_grants(MapReader& roles, CommandRoles& out) {
  for (int i = 0; i < kCommandRoleCount; ++i) {
    const auto role = static_cast<CommandRole>(i);
    MapReader grant = roles.map(to_string(role), Presence::kOptional);
    grant.optional("users", out[role].uids, ListOf<UserId>{0, kMaxAllowedIds, {}});
    grant.optional("groups", out[role].gids, ListOf<GroupId>{0, kMaxAllowedIds, {}});
  }
}

constexpr const char* kRoleNames = "observer, operator, engineer or test_bench";

bool is_role_name(std::string_view name) {
  for (int i = 0; i < kCommandRoleCount; ++i) {
    if (name == to_string(static_cast<CommandRole>(i))) {
      return true;
    }
  }
  return false;
}

bool parse_value(const ValueNode& node, CommandRoles& out, const RoleMap&) {
  if (!node.is_map()) {
    return node.expected(std::string("a map of roles (") + kRoleNames + ") to {users, groups}");
  }
  const std::size_t errors_before = node.context().diagnostics.error_count();
  MapReader roles(node);
  for (const auto& kv : node.node()) {
    if (!kv.first.IsScalar() || is_role_name(kv.first.Scalar())) {
      continue;
    }
    const std::string& name = kv.first.Scalar();
    const ValueNode key(kv.first, node.path() + '.' + name, node.file(), kv.first.Mark(),
                        node.context());
    key.error(std::string("expected a role (") + kRoleNames + "), got " + name);
    roles.declare(name);  // reported here, not again as an unknown key
  }
  read_role_grants(roles, out);
  roles.finish();
  out.configured = true;
  return node.context().diagnostics.error_count() == errors_before;
}
std::string format_value(const CommandRoles& value, const RoleMap&) {
  return value.configured ? "present" : "absent";
}
std::string describe_value(const CommandRoles&, const RoleMap&) {
  return std::string("a map of roles (") + kRoleNames + ") to {users, groups}";
}

/// Whether the user `uid` passes `policy` by its uid or the groups of its passwd entry.
bool admitted_user(const PeerCredentialPolicy& policy, uid_t uid) {
  PeerCredentials peer;
  peer.uid = uid;
  passwd entry{};
  std::vector<char> buffer(16384);
  passwd* found = nullptr;
  if (getpwuid_r(uid, &entry, buffer.data(), buffer.size(), &found) == 0 && found != nullptr) {
    peer.gid = entry.pw_gid;
    int count = 64;
    std::vector<gid_t> groups(static_cast<std::size_t>(count));
    if (getgrouplist(entry.pw_name, entry.pw_gid, groups.data(), &count) < 0) {
      groups.resize(static_cast<std::size_t>(count));
      getgrouplist(entry.pw_name, entry.pw_gid, groups.data(), &count);
    }
    groups.resize(static_cast<std::size_t>(std::max(count, 0)));
    peer.groups = std::move(groups);
  } else {
    peer.gid = static_cast<gid_t>(-1);
  }
  return policy.allows(peer);
}

}  // namespace

void read_command_section(MapReader& r, CommandServerSettings& s) {
  r.optional("socket_path", s.socket_path, SocketPath{});
  r.optional("socket_mode", s.socket_mode, SocketMode{});
  r.optional("socket_group", s.socket_group, OptionalGroup{});
  r.optional("allow_root", s.policy.allow_root);
  r.optional("allowed_users", s.policy.allowed_uids, ListOf<UserId>{0, kMaxAllowedIds, {}});
  r.optional("allowed_groups", s.policy.allowed_gids, ListOf<GroupId>{0, kMaxAllowedIds, {}});
  const bool roles_given = r.has("roles");
  r.optional("roles", s.roles, RoleMap{});
  if (!roles_given) {
    MapReader absent = r.map("roles", Presence::kOptional);
    read_role_grants(absent, s.roles);
  }
  r.optional("max_clients", s.max_clients, IntRange{1, 64});
  r.optional("client_idle_timeout_s", s.client_idle_timeout_s, RealRange::positive());
  r.optional("max_request_bytes", s.max_request_bytes, IntRange{256, 1u << 20});
  r.optional("allow_fault_injection", s.allow_fault_injection);
}

void check_command_section(const CommandServerSettings& s, Validator& v) {
  const PeerCredentialPolicy& policy = s.policy;
  if (!policy.allow_root && policy.allowed_uids.empty() && policy.allowed_gids.empty()) {
    v.warning("daemon.command.allow_root",
              "false with no allowed_users and no allowed_groups: nobody may use the command "
              "socket");
  }
  // Roles do not admit: a user granted a role but refused at connect is a mistake.
  for (int i = 0; i < kCommandRoleCount; ++i) {
    const auto role = static_cast<CommandRole>(i);
    for (const uid_t uid : s.roles[role].uids) {
      if (!admitted_user(policy, uid)) {
        v.warning("daemon.command.roles." + std::string(to_string(role)) + ".users",
                  "uid " + std::to_string(uid) + " holds the " + to_string(role) +
                      " role but may not connect: admit it with daemon.command.allowed_users "
                      "or allowed_groups");
      }
    }
  }
}

}  // namespace cablecue::config
