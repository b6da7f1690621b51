#pragma once
/// @file
/// `cablecuectl status` for a person: the daemon's status reply (docs/interfaces.md, "status")
/// as a short report — the state, the fault with what to do about it, the reference and the
/// estimate, and a table with one row per drive. Fields the reply lacks are left out, so that
/// an older or newer daemon still prints what it has.

#include <nlohmann/json.hpp>
#include <string>

namespace cablecue::tools {

/// The report, lines ending in '\n'. `status` is the reply's data (without "ok"/"command").
std::string status_report(const nlohmann::json& status);

}  // namespace cablecue::tools
