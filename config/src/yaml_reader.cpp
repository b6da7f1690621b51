#include "cablecue/config/yaml_reader.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <system_error>

namespace cablecue::config {

SourceLocation to_location(const std::string& file, const YAML::Mark& mark) {
  if (mark.is_null() || mark.line < 0) {
    return {file, 0, 0};
  }
  return {file, mark.line + 1, mark.column + 1};
}

// --- ValueNode -------------------------------------------------------------------------------

ValueNode::ValueNode(const YAML::Node& node, std::string path, std::string file,
                     YAML::Mark key_mark, ReadContext& context)
    : node_(node),
      path_(std::move(path)),
      file_(std::move(file)),
      key_mark_(key_mark),
      context_(&context) {}

SourceLocation ValueNode::location() const {
  if (is_null() || node_.Mark().is_null()) {
    return to_location(file_, key_mark_);
  }
  return to_location(file_, node_.Mark());
}

SourceLocation ValueNode::key_location() const {
  return to_location(file_, key_mark_);
}

bool ValueNode::is_null() const {
  return !node_.IsDefined() || node_.IsNull();
}
bool ValueNode::is_scalar() const {
  return node_.IsDefined() && node_.IsScalar();
}
bool ValueNode::is_plain_scalar() const {
  return is_scalar() && node_.Tag() == "?";
}
bool ValueNode::is_sequence() const {
  return node_.IsDefined() && node_.IsSequence();
}
bool ValueNode::is_map() const {
  return node_.IsDefined() && node_.IsMap();
}
const std::string& ValueNode::scalar() const {
  return node_.Scalar();
}
std::size_t ValueNode::size() const {
  return is_sequence() ? node_.size() : 0;
}

ValueNode ValueNode::element(std::size_t i) const {
  const YAML::Node e = node_[i];
  const YAML::Mark mark = e.Mark().is_null() ? node_.Mark() : e.Mark();
  return ValueNode(e, path_ + '[' + std::to_string(i) + ']', file_, mark, *context_);
}

std::string ValueNode::found() const {
  if (is_null()) {
    return "null";
  }
  if (is_sequence()) {
    const std::size_t n = node_.size();
    if (n == 0) {
      return "an empty list";
    }
    return "a list of " + std::to_string(n) + (n == 1 ? " element" : " elements");
  }
  if (is_map()) {
    return "a map";
  }
  std::string text = node_.Scalar();
  constexpr std::size_t kMaxShown = 40;
  if (text.size() > kMaxShown) {
    text = text.substr(0, kMaxShown) + "...";
  }
  if (!is_plain_scalar()) {
    return '"' + text + '"';
  }
  return text;
}

bool ValueNode::expected(std::string_view what) const {
  return error("expected " + std::string(what) + ", got " + found());
}

bool ValueNode::error(std::string message) const {
  context_->diagnostics.error(location(), path_, std::move(message));
  return false;
}

// --- Scalar syntax ----------------------------------------------------------------------------

std::optional<double> parse_real(std::string_view text) {
  if (!text.empty() && text.front() == '+') {
    text.remove_prefix(1);
  }
  if (text.empty()) {
    return std::nullopt;
  }
  // Only digits, sign, point and exponent: no "inf", "nan" or hexadecimal floats.
  const bool plain_number = std::all_of(text.begin(), text.end(), [](char c) {
    return (c >= '0' && c <= '9') || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E';
  });
  if (!plain_number) {
    return std::nullopt;
  }
  double value = 0.0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc{} || ptr != text.data() + text.size() || !std::isfinite(value)) {
    return std::nullopt;
  }
  return value;
}

std::optional<IntegerValue> parse_integer(std::string_view text) {
  IntegerValue v;
  if (!text.empty() && (text.front() == '+' || text.front() == '-')) {
    v.negative = text.front() == '-';
    text.remove_prefix(1);
  }
  int base = 10;
  if (text.size() > 2 && text[0] == '0' && (text[1] == 'x' || text[1] == 'X')) {
    base = 16;
    text.remove_prefix(2);
  }
  if (text.empty() || text.front() == '+' || text.front() == '-') {
    return std::nullopt;
  }
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v.magnitude, base);
  if (ec != std::errc{} || ptr != text.data() + text.size()) {
    return std::nullopt;
  }
  if (v.magnitude == 0) {
    v.negative = false;
  }
  return v;
}

std::optional<bool> parse_bool(std::string_view text) {
  if (text == "true" || text == "True" || text == "TRUE") {
    return true;
  }
  if (text == "false" || text == "False" || text == "FALSE") {
    return false;
  }
  return std::nullopt;
}

// --- Ranges ------------------------------------------------------------------------------------

bool RealRange::contains(double v) const {
  const bool above = min_open ? v > min : v >= min;
  const bool below = max_open ? v < max : v <= max;
  return above && below;
}

std::string RealRange::describe_suffix() const {
  const bool has_min = std::isfinite(min);
  const bool has_max = std::isfinite(max);
  if (has_min && has_max) {
    return std::string(" in ") + (min_open ? '(' : '[') + format_real(min) + ", " +
           format_real(max) + (max_open ? ')' : ']');
  }
  if (has_min) {
    return std::string(min_open ? " > " : " >= ") + format_real(min);
  }
  if (has_max) {
    return std::string(max_open ? " < " : " <= ") + format_real(max);
  }
  return "";
}

bool IntRange::contains(const IntegerValue& v) const {
  if (v.negative) {
    // -magnitude >= min, i.e. magnitude <= -min (min < 0 needed).
    if (min >= 0) {
      return false;
    }
    const std::uint64_t neg_min = static_cast<std::uint64_t>(-(min + 1)) + 1;
    if (v.magnitude > neg_min) {
      return false;
    }
    // -magnitude <= max always holds for a non-negative max.
    return true;
  }
  return std::cmp_greater_equal(v.magnitude, min) && v.magnitude <= max;
}

std::string IntRange::describe() const {
  const bool has_min = min != std::numeric_limits<std::int64_t>::min();
  const bool has_max = max != std::numeric_limits<std::uint64_t>::max();
  if (has_min && has_max) {
    return "an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "]";
  }
  if (has_min) {
    return "an integer >= " + std::to_string(min);
  }
  if (has_max) {
    return "an integer <= " + std::to_string(max);
  }
  return "an integer";
}

std::int64_t to_int64(const IntegerValue& v) {
  if (!v.negative) {
    return static_cast<std::int64_t>(v.magnitude);
  }
  return -static_cast<std::int64_t>(v.magnitude - 1) - 1;
}

// --- Codecs ------------------------------------------------------------------------------------

std::string describe_names(std::span<const std::string_view> names) {
  std::string out = "one of ";
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i > 0) {
      out += ", ";
    }
    out += names[i];
  }
  return out;
}

bool report_bad_name(const ValueNode& node, std::span<const std::string_view> names) {
  std::string message = "expected " + describe_names(names) + ", got " + node.found();
  if (node.is_scalar()) {
    const std::string_view guess = closest_match(node.scalar(), names);
    if (!guess.empty()) {
      message += " (did you mean " + std::string(guess) + "?)";
    }
  }
  return node.error(std::move(message));
}

bool parse_value(const ValueNode& node, double& out, const RealRange& range) {
  const std::string what = describe_value(out, range);
  if (!node.is_plain_scalar()) {
    return node.expected(what);
  }
  const std::optional<double> v = parse_real(node.scalar());
  if (!v || !range.contains(*v)) {
    return node.expected(what);
  }
  out = *v;
  return true;
}
std::string format_value(const double& value, const RealRange&) {
  return format_real(value);
}
std::string describe_value(const double&, const RealRange& range) {
  return "a real number" + range.describe_suffix();
}

bool parse_value(const ValueNode& node, bool& out) {
  const std::optional<bool> v = node.is_plain_scalar() ? parse_bool(node.scalar()) : std::nullopt;
  if (!v) {
    return node.expected(describe_value(out));
  }
  out = *v;
  return true;
}
std::string format_value(const bool& value) {
  return value ? "true" : "false";
}
std::string describe_value(const bool&) {
  return "true or false";
}

bool parse_value(const ValueNode& node, std::string& out) {
  if (!node.is_scalar()) {
    return node.expected(describe_value(out));
  }
  out = node.scalar();
  return true;
}
std::string format_value(const std::string& value) {
  return value;
}
std::string describe_value(const std::string&) {
  return "a string";
}

bool parse_value(const ValueNode& node, std::filesystem::path& out, const ReadableFile&) {
  if (!node.is_scalar()) {
    return node.expected("a file name");
  }
  if (node.scalar().empty()) {
    out.clear();
    return true;
  }
  const std::filesystem::path name(node.scalar());
  const std::filesystem::path resolved =
      (name.is_absolute() ? name : std::filesystem::path(node.file()).parent_path() / name)
          .lexically_normal();
  std::error_code ec;
  std::string problem;
  if (std::filesystem::is_directory(resolved, ec)) {
    problem = "is a directory";
  } else if (::access(resolved.c_str(), R_OK) != 0) {
    problem = std::generic_category().message(errno);
  }
  if (!problem.empty()) {
    return node.error("expected a readable file, got " + resolved.string() + " (" + problem + ")");
  }
  out = std::filesystem::absolute(resolved, ec);
  if (ec) {
    out = resolved;
  }
  return true;
}
std::string format_value(const std::filesystem::path& value, const ReadableFile&) {
  return value.string();
}
std::string describe_value(const std::filesystem::path&, const ReadableFile&) {
  return "a readable file";
}

bool parse_value(const ValueNode& node, std::string& out, const OneOf& choices) {
  if (node.is_scalar()) {
    const auto it = std::find(choices.names.begin(), choices.names.end(), node.scalar());
    if (it != choices.names.end()) {
      out = node.scalar();
      return true;
    }
  }
  return report_bad_name(node, choices.names);
}
std::string format_value(const std::string& value, const OneOf&) {
  return value;
}
std::string describe_value(const std::string&, const OneOf& choices) {
  return describe_names(choices.names);
}

namespace {

std::string real_list_text(int n, const RealRange& range) {
  return "a list of " + std::to_string(n) + " real numbers" + range.describe_suffix();
}

}  // namespace

std::string describe_real_array(int rows, int cols, const RealRange& range) {
  if (cols == 1) {
    return real_list_text(rows, range);
  }
  return "a list of " + std::to_string(rows) + " rows of " + std::to_string(cols) +
         " real numbers" + range.describe_suffix();
}

bool parse_real_array(const ValueNode& node, int rows, int cols, double* column_major,
                      const RealRange& range) {
  const auto n_rows = static_cast<std::size_t>(rows);
  const auto n_cols = static_cast<std::size_t>(cols);
  if (!node.is_sequence() || node.size() != n_rows) {
    return node.expected(describe_real_array(rows, cols, range));
  }
  bool ok = true;
  const std::string element_text = "a real number" + range.describe_suffix();
  for (std::size_t i = 0; i < n_rows; ++i) {
    const ValueNode row = node.element(i);
    if (cols == 1) {
      const std::optional<double> v =
          row.is_plain_scalar() ? parse_real(row.scalar()) : std::nullopt;
      if (!v || !range.contains(*v)) {
        ok = row.expected(element_text);
        continue;
      }
      column_major[i] = *v;
      continue;
    }
    if (!row.is_sequence() || row.size() != n_cols) {
      ok = row.expected(real_list_text(cols, range));
      continue;
    }
    for (std::size_t j = 0; j < n_cols; ++j) {
      const ValueNode e = row.element(j);
      const std::optional<double> v = e.is_plain_scalar() ? parse_real(e.scalar()) : std::nullopt;
      if (!v || !range.contains(*v)) {
        ok = e.expected(element_text);
        continue;
      }
      column_major[j * n_rows + i] = *v;
    }
  }
  return ok;
}

std::string format_real_array(int rows, int cols, const double* column_major) {
  const auto n_rows = static_cast<std::size_t>(rows);
  const auto n_cols = static_cast<std::size_t>(cols);
  std::string out = "[";
  for (std::size_t i = 0; i < n_rows; ++i) {
    if (i > 0) {
      out += ", ";
    }
    if (cols == 1) {
      out += format_real(column_major[i]);
      continue;
    }
    out += '[';
    for (std::size_t j = 0; j < n_cols; ++j) {
      if (j > 0) {
        out += ", ";
      }
      out += format_real(column_major[j * n_rows + i]);
    }
    out += ']';
  }
  return out + ']';
}

// --- MapReader -------------------------------------------------------------------------------

MapReader::MapReader(std::string path, std::string file, SourceLocation where, ReadContext& context)
    : path_(std::move(path)),
      file_(std::move(file)),
      location_(std::move(where)),
      context_(&context) {}

MapReader::MapReader(const ValueNode& value)
    : MapReader(value.path(), value.file(), value.key_location(), value.context()) {
  if (!value.is_map()) {
    value.expected("a map");
    quiet_ = true;
    return;
  }
  for (const auto& kv : value.node()) {
    const YAML::Node& key = kv.first;
    if (!key.IsScalar()) {
      context_->diagnostics.error(to_location(file_, key.Mark()), path_,
                                  "expected a plain key, got a non-scalar key");
      continue;
    }
    const std::string name = key.Scalar();
    if (const Entry* first = find(name)) {
      const SourceLocation at = to_location(file_, first->key_mark);
      context_->diagnostics.error(to_location(file_, key.Mark()), child_path(name),
                                  "duplicate key (first at line " + std::to_string(at.line) +
                                      ", column " + std::to_string(at.column) + ")");
      continue;
    }
    entries_.push_back({name, key.Mark(), kv.second});
  }
}

MapReader MapReader::absent(std::string path, const SourceLocation& where, ReadContext& context,
                            bool quiet) {
  MapReader r(std::move(path), where.file, where, context);
  r.quiet_ = quiet;
  return r;
}

MapReader::MapReader(MapReader&& other) noexcept
    : path_(std::move(other.path_)),
      file_(std::move(other.file_)),
      location_(std::move(other.location_)),
      context_(other.context_),
      entries_(std::move(other.entries_)),
      declared_(std::move(other.declared_)),
      quiet_(other.quiet_),
      finished_(other.finished_) {
  other.finished_ = true;
}

MapReader::~MapReader() {
  finish();
}

std::string MapReader::child_path(std::string_view key) const {
  if (path_.empty()) {
    return std::string(key);
  }
  return path_ + '.' + std::string(key);
}

const MapReader::Entry* MapReader::find(std::string_view key) const {
  const auto it =
      std::find_if(entries_.begin(), entries_.end(), [&](const Entry& e) { return e.key == key; });
  return it == entries_.end() ? nullptr : &*it;
}

bool MapReader::has(std::string_view key) const {
  return find(key) != nullptr;
}

void MapReader::declare(std::string_view key) {
  if (std::find(declared_.begin(), declared_.end(), key) == declared_.end()) {
    declared_.emplace_back(key);
  }
}

void MapReader::record(const std::string& path, SourceLocation where, bool from_file,
                       std::string value) {
  context_->keys.record(path, {std::move(where), from_file, std::move(value)});
}

void MapReader::missing(const std::string& path, std::string_view expected) {
  if (quiet_) {
    return;
  }
  context_->diagnostics.error(location_, path,
                              "missing required key (expected " + std::string(expected) + ")");
}

MapReader MapReader::map(std::string_view key, Presence presence) {
  declare(key);
  const std::string path = child_path(key);
  if (const Entry* e = find(key)) {
    return MapReader(ValueNode(e->value, path, file_, e->key_mark, *context_));
  }
  if (presence == Presence::kRequired) {
    missing(path, "a map");
  }
  return absent(path, location_, *context_, presence == Presence::kRequired || quiet_);
}

std::optional<ValueNode> MapReader::value(std::string_view key, Presence presence,
                                          std::string_view expected) {
  declare(key);
  const std::string path = child_path(key);
  if (const Entry* e = find(key)) {
    return ValueNode(e->value, path, file_, e->key_mark, *context_);
  }
  if (presence == Presence::kRequired) {
    missing(path, expected);
  }
  return std::nullopt;
}

std::optional<ValueNode> MapReader::sequence(std::string_view key, Presence presence,
                                             std::size_t min_size, std::size_t max_size) {
  std::string what = "a list of ";
  if (min_size == max_size) {
    what += std::to_string(min_size);
  } else if (max_size == std::numeric_limits<std::size_t>::max()) {
    what += "at least " + std::to_string(min_size);
  } else {
    what += std::to_string(min_size) + " to " + std::to_string(max_size);
  }
  what += max_size == 1 ? " element" : " elements";
  std::optional<ValueNode> v = value(key, presence, what);
  if (!v) {
    return std::nullopt;
  }
  if (!v->is_sequence() || v->size() < min_size || v->size() > max_size) {
    v->expected(what);
    return std::nullopt;
  }
  return v;
}

void MapReader::finish() {
  if (finished_) {
    return;
  }
  finished_ = true;
  std::vector<std::string_view> known(declared_.begin(), declared_.end());
  for (const Entry& e : entries_) {
    if (std::find(known.begin(), known.end(), e.key) != known.end()) {
      continue;
    }
    std::string message = "unknown key";
    const std::string_view guess = closest_match(e.key, known);
    if (!guess.empty()) {
      message += " (did you mean " + std::string(guess) + "?)";
    }
    context_->diagnostics.error(to_location(file_, e.key_mark), child_path(e.key),
                                std::move(message));
  }
}

}  // namespace cablecue::config
