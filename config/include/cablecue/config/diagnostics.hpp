#pragma once
/// @file
/// Configuration diagnostics: where a problem is (file:line:column), which key (full dotted path,
/// e.g. `controller.qp.max_iterations`), and what was expected and found. Also the key index: a
/// record of every key a loader read (its location, whether it came from a file or was a built-in
/// default, and its value in canonical text), used to locate cross-field errors and to compare a
/// reloaded configuration with the running one.
///
/// Message form (one line each, as compilers print them):
///
///     config/controller.yaml:12:18: controller.horizon: expected an integer in [2, 1000], got 1
///     config/cablecue.yaml:3:5: warning: controller.horizon: ...
///
/// Line and column are 1-based; a location without a line prints as `file:`.

#include <cstddef>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace cablecue::config {

/// A position in a configuration file. `line == 0`: the file as a whole (or no file at all when
/// `file` is empty too).
struct SourceLocation {
  std::string file;
  int line = 0;    ///< 1-based, 0 = unknown
  int column = 0;  ///< 1-based, 0 = unknown
};

enum class Severity { kError, kWarning };

/// One problem found in a configuration.
struct Diagnostic {
  Severity severity = Severity::kError;
  SourceLocation where;
  std::string key;      ///< full dotted key path (may be empty, e.g. for YAML syntax errors)
  std::string message;  ///< e.g. "expected an integer in [2, 1000], got 1"
};

/// "file:line:column: [warning: ]key: message".
std::string format_diagnostic(const Diagnostic& diagnostic);

/// One formatted diagnostic per line, each line ending in '\n'.
std::string format_errors(std::span<const Diagnostic> diagnostics);

/// Collects diagnostics while a configuration is read (never stops at the first one).
class Diagnostics {
 public:
  void error(SourceLocation where, std::string key, std::string message);
  void warning(SourceLocation where, std::string key, std::string message);

  [[nodiscard]] const std::vector<Diagnostic>& errors() const { return errors_; }
  [[nodiscard]] const std::vector<Diagnostic>& warnings() const { return warnings_; }
  [[nodiscard]] std::size_t error_count() const { return errors_.size(); }
  [[nodiscard]] bool has_errors() const { return !errors_.empty(); }

  /// Orders errors and warnings by file (in the order of `files`, unknown files last), line and
  /// column; diagnostics at the same place keep the order they were reported in.
  void sort(std::span<const std::string> files);

  std::vector<Diagnostic> take_errors() { return std::move(errors_); }
  std::vector<Diagnostic> take_warnings() { return std::move(warnings_); }

 private:
  std::vector<Diagnostic> errors_;
  std::vector<Diagnostic> warnings_;
};

/// What the loader knows about one key it read.
struct KeyRecord {
  SourceLocation where;    ///< the value in the file, or the enclosing map when defaulted
  bool from_file = false;  ///< false: the key was absent and the built-in default was used
  std::string value;       ///< canonical text of the parsed value, e.g. "0.05", "[1, 1, 1]"
};

/// Every key read, by full path ("machine.cables[3].outlet"). Filled by MapReader.
class KeyIndex {
 public:
  void record(std::string path, KeyRecord record);

  /// The record of `path`, or nullptr.
  [[nodiscard]] const KeyRecord* find(std::string_view path) const;

  /// Where `path` is: its own record, else the nearest recorded key that extends or encloses it
  /// (for a vector element "a.b[2]" the vector "a.b"), else an empty location.
  [[nodiscard]] SourceLocation location(std::string_view path) const;

  [[nodiscard]] const std::map<std::string, KeyRecord, std::less<>>& records() const {
    return records_;
  }

 private:
  std::map<std::string, KeyRecord, std::less<>> records_;
};

/// The closest of `candidates` to `word` when it is close enough to be a likely typo (edit
/// distance at most max(1, |word| / 3)), else an empty view.
std::string_view closest_match(std::string_view word, std::span<const std::string_view> candidates);

/// Shortest text that reads back as exactly `value` ("0.05", "1e-10", "190").
std::string format_real(double value);

}  // namespace cablecue::config
