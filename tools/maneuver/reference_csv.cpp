#include "maneuver/reference_csv.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <istream>
#include <ostream>
#include <string_view>

namespace cablecue::maneuver {

namespace {

// Appends v with 6 decimals; values that print as zero lose their sign.
void append_number(std::string& line, double v) {
  if (std::abs(v) < 5e-7) v = 0.0;
  std::array<char, 64> buf{};
  const int n = std::snprintf(buf.data(), buf.size(), "%.6f", v);
  line.append(buf.data(), static_cast<std::size_t>(n));
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.back() == '\r' || s.back() == ' ' || s.back() == '\t'))
    s.remove_suffix(1);
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  return s;
}

bool parse_row(std::string_view s, std::array<double, 7>& v) {
  std::size_t field = 0;
  while (field < v.size()) {
    const std::size_t comma = s.find(',');
    const std::string_view item = trim(s.substr(0, comma));
    const char* end = item.data() + item.size();
    const auto [ptr, ec] = std::from_chars(item.data(), end, v[field]);
    if (ec != std::errc() || ptr != end || !std::isfinite(v[field])) return false;
    ++field;
    if (comma == std::string_view::npos) break;
    s.remove_prefix(comma + 1);
    if (field == v.size()) return false;  // more than 7 fields
  }
  return field == v.size();
}

}  // namespace

void write_reference_csv(std::ostream& out, const ReferenceSignal& signal,
                         const std::vector<std::string>& comments) {
  for (const auto& c : comments) out << "# " << c << '\n';
  out << kReferenceHeader << '\n';
  std::string line;
  for (Eigen::Index k = 0; k < signal.size(); ++k) {
    line.clear();
    append_number(line, signal.t(k));
    for (int j = 0; j < 6; ++j) {
      line.push_back(',');
      append_number(line, signal.y(k, j));
    }
    line.push_back('\n');
    out << line;
  }
}

CsvReadResult read_reference_csv(std::istream& in, ReferenceSignal& signal,
                                 std::vector<std::string>* comments) {
  std::vector<std::array<double, 7>> rows;
  std::string raw;
  int line_no = 0;
  bool header_seen = false;
  const auto fail = [&](CsvStatus status, std::string message) {
    return CsvReadResult{status, line_no, std::move(message)};
  };
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string_view s = trim(raw);
    if (s.empty()) continue;
    if (s.front() == '#') {
      if (comments != nullptr) comments->emplace_back(trim(s.substr(1)));
      continue;
    }
    if (!header_seen) {
      if (s != kReferenceHeader) {
        return fail(CsvStatus::kMissingHeader,
                    "expected header '" + std::string(kReferenceHeader) + "'");
      }
      header_seen = true;
      continue;
    }
    std::array<double, 7> v{};
    if (!parse_row(s, v)) return fail(CsvStatus::kBadRow, "expected 7 finite numbers");
    if (!rows.empty() && !(v[0] > rows.back()[0])) {
      return fail(CsvStatus::kTimeNotIncreasing, "t does not increase");
    }
    rows.push_back(v);
  }
  if (!header_seen) return fail(CsvStatus::kMissingHeader, "no header line");
  if (rows.empty()) return fail(CsvStatus::kEmpty, "no samples");
  const auto n = static_cast<Eigen::Index>(rows.size());
  signal.t.resize(n);
  signal.y.resize(n, 6);
  for (Eigen::Index k = 0; k < n; ++k) {
    const auto& r = rows[static_cast<std::size_t>(k)];
    signal.t(k) = r[0];
    for (int j = 0; j < 6; ++j) signal.y(k, j) = r[static_cast<std::size_t>(j) + 1];
  }
  return CsvReadResult{};
}

}  // namespace cablecue::maneuver
