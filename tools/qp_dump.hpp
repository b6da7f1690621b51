#pragma once
/// @file
/// QP dumps (docs/interfaces.md): one JSON file per OCP-QP, as the feedback phase solves it.
///
///   { "N": int, "x0": [..], "stages": [ { "A", "B", "b", "Q", "S", "R", "q", "r",
///                                         "idxbx", "lbx", "ubx", "idxbu", "lbu", "ubu" } ] }
///
/// Matrices are lists of rows; stage N has no A, B, b, S, R, r, idxbu, lbu, ubu. Absent bounds
/// (|value| ≥ kInfiniteBound, including ±∞) are written as ±kInfiniteBound, since JSON has no
/// infinity. Soft-bound fields are not part of the format yet. Not for the real-time path.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "cablecue/qp/ocp_qp.hpp"

namespace cablecue::tools {

/// The dump of qp as JSON text (numbers round-trip exactly).
std::string qp_dump_string(const qp::OcpQp& qp);

/// Writes the dump of qp to path. Returns false and sets error on failure.
bool write_qp_dump(const std::filesystem::path& path, const qp::OcpQp& qp, std::string& error);

/// Parses a dump. On failure returns nothing and sets error to
/// "SOURCE: JSON.PATH: expected WHAT, got WHAT" (or the JSON syntax error with its byte offset).
std::optional<qp::OcpQp> parse_qp_dump(const std::string& text, const std::string& source,
                                       std::string& error);

/// Reads and parses the dump in path (errors as parse_qp_dump, source = path).
std::optional<qp::OcpQp> read_qp_dump(const std::filesystem::path& path, std::string& error);

/// The dumps (*.json) in each directory, each directory's sorted by name, in the order given.
/// False with error ("DIR: not a directory") when one is not a directory.
bool list_qp_dumps(const std::vector<std::string>& directories,
                   std::vector<std::filesystem::path>& files, std::string& error);

}  // namespace cablecue::tools
