#pragma once
/// @file
/// Generic, strict YAML reader for configuration sections (on top of yaml-cpp).
///
/// A section reader takes a MapReader for its map and reads every key into a settings struct
/// whose fields already hold the built-in defaults:
///
/// ```cpp
/// void read_my_section(MapReader& r, MySettings& s) {
///   r.required("node_count", s.node_count, IntRange{1, 127});          // must be present
///   r.optional("period", s.period, RealRange::positive());             // default: s.period
///   r.optional("mode", s.mode, kModeNames);                            // enum by name
///   r.optional("offset", s.offset);                                    // Eigen vector: [x, y, z]
///   r.optional("node_ids", s.node_ids, IntRange{1, 127});              // std::array<int, 8>
///   r.optional("drive_ids", s.ids, ListOf<IntRange>{1, 16, {1, 127}}); // std::vector, 1 … 16
///   MapReader sub = r.map("limits", Presence::kOptional);              // nested map
///   sub.optional("max", s.max, RealRange::at_least(0.0));
///   if (std::optional<ValueNode> list = r.sequence("drives", Presence::kRequired, 1, 8)) {
///     for (std::size_t i = 0; i < list->size(); ++i) {                 // list of maps
///       MapReader drive(list->element(i));                             // "my.drives[2].id"
///       drive.required("id", s.drives[i].id, IntRange{1, 127});
///     }
///   }
/// }  // unknown keys of `r` and `sub` are reported when they go out of scope (or on finish())
/// ```
///
/// Cross-field checks after reading: Validator (validation.hpp). Hooking a section into
/// load_configuration: see configuration.hpp.
///
/// Rules every reader gets for free:
/// - The keys a map may have are the keys the reader asks for; any other key is an error
///   ("unknown key (did you mean ...?)"), reported by finish() or the destructor. Duplicate keys
///   and non-scalar keys are errors.
/// - Every error names file:line:column, the full key path, what was expected and what was found,
///   and reading goes on (all errors of a file are collected). A failed read leaves the value
///   unchanged (the default), so later reads still run.
/// - Reals: decimal or exponent notation; an integer is accepted where a real is expected;
///   non-finite values (.inf, .nan) are rejected. Integers: decimal or 0x hexadecimal; a real is
///   rejected where an integer is expected. Booleans: true/false (YAML 1.2). A quoted scalar is a
///   string, never a number or boolean. Null values are errors (omit the key to get the default).
/// - Every key read is recorded in the KeyIndex with its location and canonical value text
///   (defaults too), which cross-field validation and live reload use.
///
/// New value types: add overloads of `parse_value`, `format_value` and `describe_value` for the
/// type (and an optional spec argument) in namespace cablecue::config; MapReader finds them.
/// Not for the real-time path: allocates and may be slow; yaml-cpp exceptions never escape.

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <array>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "cablecue/config/diagnostics.hpp"

namespace cablecue::config {

/// Where a reader reports to and records into.
struct ReadContext {
  Diagnostics& diagnostics;
  KeyIndex& keys;
};

enum class Presence { kRequired, kOptional };

/// A yaml-cpp mark (0-based) as a 1-based location in `file` (line 0 when the mark is null).
SourceLocation to_location(const std::string& file, const YAML::Mark& mark);

/// One value of a configuration file with the information needed to report on it.
class ValueNode {
 public:
  /// `node` may be null or undefined; `key_mark` is the position of its key (reported for null
  /// values, whose own mark yaml-cpp puts at the next token).
  ValueNode(const YAML::Node& node, std::string path, std::string file, YAML::Mark key_mark,
            ReadContext& context);

  [[nodiscard]] const YAML::Node& node() const { return node_; }
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] const std::string& file() const { return file_; }
  [[nodiscard]] ReadContext& context() const { return *context_; }
  [[nodiscard]] SourceLocation location() const;
  /// Location of the value's key (of the element itself for list elements).
  [[nodiscard]] SourceLocation key_location() const;

  [[nodiscard]] bool is_null() const;
  [[nodiscard]] bool is_scalar() const;
  /// An unquoted scalar (numbers and booleans must be plain).
  [[nodiscard]] bool is_plain_scalar() const;
  [[nodiscard]] bool is_sequence() const;
  [[nodiscard]] bool is_map() const;
  [[nodiscard]] const std::string& scalar() const;
  /// Number of elements of a sequence (0 otherwise).
  [[nodiscard]] std::size_t size() const;
  /// Element i of a sequence, path "path[i]".
  [[nodiscard]] ValueNode element(std::size_t i) const;

  /// What the file has here, for messages: `190`, `"abc"`, `a list of 3 elements`, `a map`,
  /// `null`.
  [[nodiscard]] std::string found() const;
  /// Reports "path: expected <what>, got <found()>" at this value; returns false.
  bool expected(std::string_view what) const;
  /// Reports "path: <message>" at this value; returns false.
  bool error(std::string message) const;

 private:
  YAML::Node node_;
  std::string path_;
  std::string file_;
  YAML::Mark key_mark_;
  ReadContext* context_;
};

// ---------------------------------------------------------------------------------------------
// Scalar syntax (exposed for custom value types).

/// A decimal real ("190", "-9.81", "1e-10", "+.5"); nullopt for anything else or non-finite.
std::optional<double> parse_real(std::string_view text);

/// An integer as sign and magnitude, so every int64 and uint64 value fits.
struct IntegerValue {
  bool negative = false;
  std::uint64_t magnitude = 0;
};
/// A decimal ("-12", "+3") or hexadecimal ("0x1F") integer; nullopt otherwise (also for "1.0").
std::optional<IntegerValue> parse_integer(std::string_view text);

/// YAML 1.2 core booleans: true/True/TRUE/false/False/FALSE.
std::optional<bool> parse_bool(std::string_view text);

// ---------------------------------------------------------------------------------------------
// Value specs and codecs.

/// Allowed interval of a real value; open or closed at either end.
struct RealRange {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;
  bool max_open = false;

  static constexpr RealRange any() { return {}; }
  static constexpr RealRange positive() { return {0.0, kInf, true, false}; }
  static constexpr RealRange non_negative() { return {0.0, kInf, false, false}; }
  static constexpr RealRange at_least(double lo) { return {lo, kInf, false, false}; }
  static constexpr RealRange greater_than(double lo) { return {lo, kInf, true, false}; }
  static constexpr RealRange closed(double lo, double hi) { return {lo, hi, false, false}; }
  /// (lo, hi]
  static constexpr RealRange left_open(double lo, double hi) { return {lo, hi, true, false}; }
  /// [lo, hi)
  static constexpr RealRange right_open(double lo, double hi) { return {lo, hi, false, true}; }
  /// (lo, hi)
  static constexpr RealRange open(double lo, double hi) { return {lo, hi, true, true}; }

  [[nodiscard]] bool contains(double v) const;
  /// "", " > 0", " >= 0", " <= 5", " in (0, 1]".
  [[nodiscard]] std::string describe_suffix() const;

 private:
  static constexpr double kInf = std::numeric_limits<double>::infinity();
};

/// Allowed interval of an integer, closed; the defaults mean "whatever the target type holds".
/// `max` is unsigned so that every uint64 fits (an upper end below 0 cannot be expressed).
struct IntRange {
  std::int64_t min = std::numeric_limits<std::int64_t>::min();
  std::uint64_t max = std::numeric_limits<std::uint64_t>::max();

  static constexpr IntRange at_least(std::int64_t lo) {
    return {lo, std::numeric_limits<std::uint64_t>::max()};
  }
  /// The range further limited to what T can hold.
  template <std::integral T>
  [[nodiscard]] constexpr IntRange clamped_to() const {
    IntRange r = *this;
    if (std::cmp_less(r.min, std::numeric_limits<T>::min())) {
      r.min = static_cast<std::int64_t>(std::numeric_limits<T>::min());
    }
    if (std::cmp_greater(r.max, std::numeric_limits<T>::max())) {
      r.max = static_cast<std::uint64_t>(std::numeric_limits<T>::max());
    }
    return r;
  }
  [[nodiscard]] bool contains(const IntegerValue& v) const;
  /// "an integer", "an integer >= 0", "an integer in [2, 1000]".
  [[nodiscard]] std::string describe() const;
};

/// A name of an enumerator as written in the file.
template <class E>
struct EnumName {
  E value;
  std::string_view name;
};

/// A string restricted to a list of names.
struct OneOf {
  std::span<const std::string_view> names;
};

/// "one of a, b, c".
std::string describe_names(std::span<const std::string_view> names);
/// Reports "expected one of ..., got x (did you mean y?)"; returns false.
bool report_bad_name(const ValueNode& node, std::span<const std::string_view> names);

// Reals.
bool parse_value(const ValueNode& node, double& out, const RealRange& range = {});
std::string format_value(const double& value, const RealRange& range = {});
std::string describe_value(const double& value, const RealRange& range = {});

// Integers (any integral type but bool).
template <class T>
concept IntegerType = std::integral<T> && !std::same_as<T, bool>;
std::int64_t to_int64(const IntegerValue& v);  ///< precondition: fits
template <IntegerType T>
bool parse_value(const ValueNode& node, T& out, const IntRange& range = {}) {
  const IntRange r = range.clamped_to<T>();
  if (!node.is_plain_scalar()) {
    return node.expected(r.describe());
  }
  const std::optional<IntegerValue> v = parse_integer(node.scalar());
  if (!v || !r.contains(*v)) {
    return node.expected(r.describe());
  }
  out = v->negative ? static_cast<T>(to_int64(*v)) : static_cast<T>(v->magnitude);
  return true;
}
template <IntegerType T>
std::string format_value(const T& value, const IntRange& = {}) {
  return std::to_string(value);
}
template <IntegerType T>
std::string describe_value(const T&, const IntRange& range = {}) {
  return range.clamped_to<T>().describe();
}

// Booleans.
bool parse_value(const ValueNode& node, bool& out);
std::string format_value(const bool& value);
std::string describe_value(const bool& value);

// Strings: any scalar; with OneOf, one of the names.
bool parse_value(const ValueNode& node, std::string& out);
std::string format_value(const std::string& value);
std::string describe_value(const std::string& value);
bool parse_value(const ValueNode& node, std::string& out, const OneOf& choices);
std::string format_value(const std::string& value, const OneOf& choices);
std::string describe_value(const std::string& value, const OneOf& choices);

// Files: empty, or a readable file, resolved against the directory of the YAML file that names
// it (an absolute path).
struct ReadableFile {};
bool parse_value(const ValueNode& node, std::filesystem::path& out, const ReadableFile&);
std::string format_value(const std::filesystem::path& value, const ReadableFile&);
std::string describe_value(const std::filesystem::path& value, const ReadableFile&);

// Enums by name.
template <class E>
concept EnumType = std::is_enum_v<E>;
template <EnumType E, std::size_t N>
bool parse_value(const ValueNode& node, E& out, const std::array<EnumName<E>, N>& names) {
  std::array<std::string_view, N> texts{};
  for (std::size_t i = 0; i < N; ++i) {
    texts[i] = names[i].name;
  }
  if (node.is_scalar()) {
    for (const EnumName<E>& n : names) {
      if (node.scalar() == n.name) {
        out = n.value;
        return true;
      }
    }
  }
  return report_bad_name(node, texts);
}
template <EnumType E, std::size_t N>
std::string format_value(const E& value, const std::array<EnumName<E>, N>& names) {
  for (const EnumName<E>& n : names) {
    if (n.value == value) {
      return std::string(n.name);
    }
  }
  return "?";
}
template <EnumType E, std::size_t N>
std::string describe_value(const E&, const std::array<EnumName<E>, N>& names) {
  std::array<std::string_view, N> texts{};
  for (std::size_t i = 0; i < N; ++i) {
    texts[i] = names[i].name;
  }
  return describe_names(texts);
}

// Fixed-size Eigen vectors ([a, b, c]) and matrices (list of rows), every element in `range`.
bool parse_real_array(const ValueNode& node, int rows, int cols, double* column_major,
                      const RealRange& range);
std::string format_real_array(int rows, int cols, const double* column_major);
std::string describe_real_array(int rows, int cols, const RealRange& range);

template <int R, int C, int O>
bool parse_value(const ValueNode& node, Eigen::Matrix<double, R, C, O>& out,
                 const RealRange& range = {}) {
  static_assert(R > 0 && C > 0, "fixed-size matrices only");
  Eigen::Matrix<double, R, C> tmp;
  if (!parse_real_array(node, R, C, tmp.data(), range)) {
    return false;
  }
  out = tmp;
  return true;
}
template <int R, int C, int O>
std::string format_value(const Eigen::Matrix<double, R, C, O>& value, const RealRange& = {}) {
  if constexpr ((O & Eigen::RowMajor) != 0 && R > 1 && C > 1) {
    const Eigen::Matrix<double, R, C> column_major = value;
    return format_real_array(R, C, column_major.data());
  } else {
    return format_real_array(R, C, value.data());
  }
}
template <int R, int C, int O>
std::string describe_value(const Eigen::Matrix<double, R, C, O>&, const RealRange& range = {}) {
  return describe_real_array(R, C, range);
}

// std::array of any readable type ([a, b, c], exactly N elements, each with the same spec).
template <class T, std::size_t N, class... Spec>
std::string describe_value(const std::array<T, N>&, const Spec&... spec) {
  return "a list of " + std::to_string(N) + " elements, each " + describe_value(T{}, spec...);
}
template <class T, std::size_t N, class... Spec>
bool parse_value(const ValueNode& node, std::array<T, N>& out, const Spec&... spec) {
  if (!node.is_sequence() || node.size() != N) {
    return node.expected(describe_value(out, spec...));
  }
  std::array<T, N> parsed = out;
  bool ok = true;
  for (std::size_t i = 0; i < N; ++i) {
    ok = parse_value(node.element(i), parsed[i], spec...) && ok;
  }
  if (ok) {
    out = parsed;
  }
  return ok;
}
template <class T, std::size_t N, class... Spec>
std::string format_value(const std::array<T, N>& value, const Spec&... spec) {
  std::string text = "[";
  for (std::size_t i = 0; i < N; ++i) {
    text += (i > 0 ? ", " : "") + format_value(value[i], spec...);
  }
  return text + ']';
}

// Variable-length lists of a readable type ([a, b], min_size … max_size elements).
/// Spec of a std::vector value: its allowed length and the spec of each element.
template <class ElementSpec>
struct ListOf {
  std::size_t min_size = 0;
  std::size_t max_size = std::numeric_limits<std::size_t>::max();
  ElementSpec element{};
};
template <class T, class ElementSpec>
std::string describe_value(const std::vector<T>&, const ListOf<ElementSpec>& spec) {
  const std::string each = ", each " + describe_value(T{}, spec.element);
  if (spec.min_size == spec.max_size) {
    return "a list of " + std::to_string(spec.min_size) + " elements" + each;
  }
  if (spec.max_size == std::numeric_limits<std::size_t>::max()) {
    return "a list of at least " + std::to_string(spec.min_size) + " elements" + each;
  }
  return "a list of " + std::to_string(spec.min_size) + " to " + std::to_string(spec.max_size) +
         " elements" + each;
}
template <class T, class ElementSpec>
bool parse_value(const ValueNode& node, std::vector<T>& out, const ListOf<ElementSpec>& spec) {
  if (!node.is_sequence() || node.size() < spec.min_size || node.size() > spec.max_size) {
    return node.expected(describe_value(out, spec));
  }
  std::vector<T> parsed(node.size());
  bool ok = true;
  for (std::size_t i = 0; i < parsed.size(); ++i) {
    ok = parse_value(node.element(i), parsed[i], spec.element) && ok;
  }
  if (ok) {
    out = std::move(parsed);
  }
  return ok;
}
template <class T, class ElementSpec>
std::string format_value(const std::vector<T>& value, const ListOf<ElementSpec>& spec) {
  std::string text = "[";
  for (std::size_t i = 0; i < value.size(); ++i) {
    text += (i > 0 ? ", " : "") + format_value(value[i], spec.element);
  }
  return text + ']';
}

// ---------------------------------------------------------------------------------------------

/// Reads one YAML map. Declares a key by reading it; reports the rest as unknown on finish().
class MapReader {
 public:
  /// Reader of the map `value`; reports once when it is not a map (then reads yield defaults).
  explicit MapReader(const ValueNode& value);
  /// Reader of a map that is not in the file: reads yield defaults, recorded at `where`; missing
  /// required keys are reported unless `quiet` (when the absence was reported already).
  static MapReader absent(std::string path, const SourceLocation& where, ReadContext& context,
                          bool quiet);

  MapReader(MapReader&& other) noexcept;
  MapReader(const MapReader&) = delete;
  MapReader& operator=(const MapReader&) = delete;
  MapReader& operator=(MapReader&&) = delete;
  ~MapReader();

  /// Reads `key` into `value`; a missing key is an error. True when read.
  template <class T, class... Spec>
  bool required(std::string_view key, T& value, const Spec&... spec) {
    return read(key, Presence::kRequired, value, spec...);
  }
  /// Reads `key` into `value` if present, else keeps (and records) the default in `value`.
  /// True unless the value in the file is invalid.
  template <class T, class... Spec>
  bool optional(std::string_view key, T& value, const Spec&... spec) {
    return read(key, Presence::kOptional, value, spec...);
  }

  /// The nested map at `key` (an absent reader when missing or not a map).
  MapReader map(std::string_view key, Presence presence);
  /// The list at `key` if present and its length is in [min_size, max_size]; errors otherwise.
  std::optional<ValueNode> sequence(std::string_view key, Presence presence, std::size_t min_size,
                                    std::size_t max_size);
  /// The raw value at `key` (declared) for custom handling; nullopt when absent (an error
  /// "missing required key (expected <expected>)" when required).
  std::optional<ValueNode> value(std::string_view key, Presence presence,
                                 std::string_view expected);

  /// Whether the file has `key` in this map (does not declare it).
  [[nodiscard]] bool has(std::string_view key) const;
  /// Declares `key` as known without reading it.
  void declare(std::string_view key);
  /// Reports unknown keys (once). Called by the destructor if not called before.
  void finish();

  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] SourceLocation location() const { return location_; }
  [[nodiscard]] ReadContext& context() const { return *context_; }
  /// "path.key" (or "key" at the top).
  [[nodiscard]] std::string child_path(std::string_view key) const;

 private:
  struct Entry {
    std::string key;
    YAML::Mark key_mark;
    YAML::Node value;
  };

  MapReader(std::string path, std::string file, SourceLocation where, ReadContext& context);

  template <class T, class... Spec>
  bool read(std::string_view key, Presence presence, T& value, const Spec&... spec) {
    declare(key);
    const std::string path = child_path(key);
    if (const Entry* e = find(key)) {
      const ValueNode node(e->value, path, file_, e->key_mark, *context_);
      T parsed = value;
      if (!parse_value(node, parsed, spec...)) {
        return false;
      }
      value = parsed;
      record(path, node.location(), true, format_value(value, spec...));
      return true;
    }
    if (presence == Presence::kRequired) {
      missing(path, describe_value(value, spec...));
      return false;
    }
    record(path, location_, false, format_value(value, spec...));
    return true;
  }

  [[nodiscard]] const Entry* find(std::string_view key) const;
  void record(const std::string& path, SourceLocation where, bool from_file, std::string value);
  void missing(const std::string& path, std::string_view expected);

  std::string path_;
  std::string file_;
  SourceLocation location_;
  ReadContext* context_;
  std::vector<Entry> entries_;
  std::vector<std::string> declared_;
  bool quiet_ = false;
  bool finished_ = false;
};

}  // namespace cablecue::config
