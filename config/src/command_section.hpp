#pragma once
// Map `daemon.command` of section `daemon` (daemon_section.cpp): the command socket's path, mode
// and group, the credential policy (flat), the roles (`roles`) and the server's limits. User
// and group names resolve to ids at load (getpwnam/getgrnam): the ids are what the daemon uses.

#include "cablecue/config/command_settings.hpp"
#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"

namespace cablecue::config {

/// Reads the `command` map into `settings`; `roles` present sets `settings.roles.configured`.
void read_command_section(MapReader& reader, CommandServerSettings& settings);

/// Warnings: a socket nobody may use, and a role granted to a user the credential policy does
/// not admit (roles do not admit).
void check_command_section(const CommandServerSettings& settings, Validator& validator);

}  // namespace cablecue::config
