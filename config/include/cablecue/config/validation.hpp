#pragma once
/// @file
/// Cross-field checks after the keys of a configuration have been read: each error is located at
/// the key it names (looked up in the KeyIndex) and worded like the reader's errors, e.g.
///
///     config/controller.yaml:30:23: controller.cable_force_min_kN: expected less than
///     controller.cable_force_max_kN (9), got 9
///
/// A value that was not in the file (built-in default) is located at its enclosing map and
/// marked "(default)".

#include <initializer_list>
#include <string>
#include <string_view>

#include "cablecue/config/diagnostics.hpp"

namespace cablecue::config {

class Validator {
 public:
  Validator(const KeyIndex& keys, Diagnostics& diagnostics);

  /// "path: expected <expected>, got <got>".
  void expected(std::string_view path, std::string_view expected, std::string_view got);
  /// "path: <message>".
  void error(std::string_view path, std::string message);
  /// "a, b, c: <message>", located at the first key.
  void error(std::initializer_list<std::string_view> paths, std::string message);
  /// "warning: path: <message>".
  void warning(std::string_view path, std::string message);

  /// a < b, else "a: expected less than b (<b>), got <a>". True when it holds.
  bool less(std::string_view a_path, double a, std::string_view b_path, double b);
  /// value <= limit, else "path: expected at most <limit> (<what>), got <value>".
  bool at_most(std::string_view path, double value, double limit, std::string_view what);
  /// value >= limit, else "path: expected at least <limit> (<what>), got <value>".
  bool at_least(std::string_view path, double value, double limit, std::string_view what);

  [[nodiscard]] const KeyIndex& keys() const { return *keys_; }
  [[nodiscard]] Diagnostics& diagnostics() const { return *diagnostics_; }

 private:
  [[nodiscard]] std::string got_suffix(std::string_view path) const;

  const KeyIndex* keys_;
  Diagnostics* diagnostics_;
};

}  // namespace cablecue::config
