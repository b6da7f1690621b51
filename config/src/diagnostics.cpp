#include "cablecue/config/diagnostics.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <limits>

namespace cablecue::config {

std::string format_diagnostic(const Diagnostic& d) {
  std::string out = d.where.file;
  if (d.where.line > 0) {
    out += ':' + std::to_string(d.where.line);
    if (d.where.column > 0) {
      out += ':' + std::to_string(d.where.column);
    }
  }
  if (!out.empty()) {
    out += ": ";
  }
  if (d.severity == Severity::kWarning) {
    out += "warning: ";
  }
  if (!d.key.empty()) {
    out += d.key + ": ";
  }
  out += d.message;
  return out;
}

std::string format_errors(std::span<const Diagnostic> diagnostics) {
  std::string out;
  for (const Diagnostic& d : diagnostics) {
    out += format_diagnostic(d) + '\n';
  }
  return out;
}

void Diagnostics::error(SourceLocation where, std::string key, std::string message) {
  errors_.push_back({Severity::kError, std::move(where), std::move(key), std::move(message)});
}

void Diagnostics::warning(SourceLocation where, std::string key, std::string message) {
  warnings_.push_back({Severity::kWarning, std::move(where), std::move(key), std::move(message)});
}

void Diagnostics::sort(std::span<const std::string> files) {
  auto rank = [&](const std::string& file) {
    const auto it = std::find(files.begin(), files.end(), file);
    return static_cast<std::size_t>(it - files.begin());
  };
  auto by_place = [&](const Diagnostic& a, const Diagnostic& b) {
    const std::size_t ra = rank(a.where.file);
    const std::size_t rb = rank(b.where.file);
    if (ra != rb) {
      return ra < rb;
    }
    if (a.where.line != b.where.line) {
      return a.where.line < b.where.line;
    }
    return a.where.column < b.where.column;
  };
  std::stable_sort(errors_.begin(), errors_.end(), by_place);
  std::stable_sort(warnings_.begin(), warnings_.end(), by_place);
}

void KeyIndex::record(std::string path, KeyRecord record) {
  records_.insert_or_assign(std::move(path), std::move(record));
}

const KeyRecord* KeyIndex::find(std::string_view path) const {
  const auto it = records_.find(path);
  return it == records_.end() ? nullptr : &it->second;
}

SourceLocation KeyIndex::location(std::string_view path) const {
  if (const KeyRecord* r = find(path)) {
    return r->where;
  }
  // A key below a recorded one (vector element) or above recorded ones (a map): nearest first.
  std::string_view p = path;
  while (!p.empty()) {
    const std::size_t cut = p.find_last_of(".[");
    if (cut == std::string_view::npos) {
      break;
    }
    p = p.substr(0, cut);
    if (const KeyRecord* r = find(p)) {
      return r->where;
    }
  }
  const auto it = records_.lower_bound(path);
  if (it != records_.end() && it->first.starts_with(path)) {
    return it->second.where;
  }
  return {};
}

namespace {

std::size_t edit_distance(std::string_view a, std::string_view b) {
  // Optimal string alignment distance (adjacent transpositions count once).
  std::vector<std::size_t> prev2(b.size() + 1), prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) {
    prev[j] = j;
  }
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        cur[j] = std::min(cur[j], prev2[j - 2] + 1);
      }
    }
    prev2 = prev;
    prev = cur;
  }
  return prev[b.size()];
}

}  // namespace

std::string_view closest_match(std::string_view word,
                               std::span<const std::string_view> candidates) {
  const std::size_t limit = std::max<std::size_t>(1, word.size() / 3);
  std::string_view best;
  std::size_t best_distance = std::numeric_limits<std::size_t>::max();
  for (std::string_view c : candidates) {
    const std::size_t d = edit_distance(word, c);
    if (d < best_distance) {
      best_distance = d;
      best = c;
    }
  }
  return best_distance <= limit ? best : std::string_view{};
}

std::string format_real(double value) {
  std::array<char, 64> buffer{};
  const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  return std::string(buffer.data(), result.ptr);
}

}  // namespace cablecue::config
