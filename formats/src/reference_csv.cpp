#include "cablecue/formats/reference_csv.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <istream>
#include <ostream>

namespace cablecue::formats {

namespace {

constexpr int kFields = 1 + kNy;

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.back() == '\r' || s.back() == ' ' || s.back() == '\t'))
    s.remove_suffix(1);
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  return s;
}

bool parse_double(std::string_view s, double& out) {
  s = trim(s);
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && ptr == end;
}

std::string number_text(double v) {
  std::array<char, 32> buf{};
  const int n = std::snprintf(buf.data(), buf.size(), "%g", v);
  return std::string(buf.data(), static_cast<std::size_t>(n));
}

// Appends v with 6 decimals; values that print as zero lose their sign.
void append_number(std::string& line, double v) {
  if (std::abs(v) < 5e-7) v = 0.0;
  std::array<char, 64> buf{};
  const int n = std::snprintf(buf.data(), buf.size(), "%.6f", v);
  line.append(buf.data(), static_cast<std::size_t>(n));
}

}  // namespace

bool read_reference_csv(std::istream& in, const std::string& source, ReferenceSignal& signal,
                        std::string& error) {
  signal = ReferenceSignal{};
  signal.source = source;
  std::vector<double> values;
  std::string raw;
  int line_no = 0;
  bool header_seen = false;
  auto fail = [&](const std::string& what) {
    error = source + ":" + std::to_string(line_no) + ": " + what;
    return false;
  };
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string_view l = trim(raw);
    if (l.empty()) continue;
    if (l.front() == '#') {
      signal.comments.emplace_back(trim(l.substr(1)));
      continue;
    }
    if (!header_seen) {
      if (l != kReferenceHeader)
        return fail("expected the header '" + std::string(kReferenceHeader) + "', got '" +
                    std::string(l) + "'");
      header_seen = true;
      continue;
    }
    std::array<double, kFields> row{};
    int n = 0;
    std::string_view rest = l;
    for (bool more = true; more;) {
      const std::size_t comma = rest.find(',');
      const std::string_view field = rest.substr(0, comma);
      more = comma != std::string_view::npos;
      if (more) rest.remove_prefix(comma + 1);
      if (n >= kFields) return fail("expected 7 fields, got more");
      if (!parse_double(field, row[n]) || !std::isfinite(row[n]))
        return fail("field " + std::to_string(n + 1) + ": expected a finite number, got '" +
                    std::string(trim(field)) + "'");
      ++n;
    }
    if (n != kFields) return fail("expected 7 fields, got " + std::to_string(n));
    if (!signal.t.empty() && !(row[0] > signal.t.back()))
      return fail("field 1: expected t > " + number_text(signal.t.back()) +
                  " (t must increase), got " + number_text(row[0]));
    for (int i = 1; i < kFields; ++i) {
      const double bound = i <= 3 ? kMaxSpecificForce : kMaxAngularVelocity;
      if (std::abs(row[i]) > bound)
        return fail("field " + std::to_string(i + 1) +
                    ": expected |value| <= " + number_text(bound) + ", got " + number_text(row[i]));
    }
    signal.t.push_back(row[0]);
    values.insert(values.end(), row.begin() + 1, row.end());
  }
  if (!header_seen)
    return fail("expected the header '" + std::string(kReferenceHeader) +
                "', got the end of the file");
  if (signal.t.empty()) return fail("expected at least one sample, got the end of the file");
  signal.y = Eigen::Map<const control::ReferenceHorizon>(
      values.data(), kNy, static_cast<Eigen::Index>(signal.t.size()));
  return true;
}

bool read_reference_csv(const std::filesystem::path& path, ReferenceSignal& signal,
                        std::string& error) {
  std::ifstream in(path);
  if (!in) {
    error = path.string() + ": cannot open the reference file";
    return false;
  }
  return read_reference_csv(in, path.string(), signal, error);
}

void write_reference_csv(std::ostream& out, const ReferenceSignal& signal) {
  for (const auto& c : signal.comments) out << "# " << c << '\n';
  out << kReferenceHeader << '\n';
  std::string line;
  for (std::size_t k = 0; k < signal.t.size(); ++k) {
    line.clear();
    append_number(line, signal.t[k]);
    for (int j = 0; j < kNy; ++j) {
      line.push_back(',');
      append_number(line, signal.y(j, static_cast<Eigen::Index>(k)));
    }
    line.push_back('\n');
    out << line;
  }
}

control::ReferenceHorizon resample(const ReferenceSignal& signal, double t0, double dt, int count) {
  control::ReferenceHorizon out(kNy, count);
  const auto& t = signal.t;
  std::size_t j = 0;
  for (int k = 0; k < count; ++k) {
    const double tk = t0 + k * dt;
    if (tk <= t.front()) {
      out.col(k) = signal.y.col(0);
      continue;
    }
    if (tk >= t.back()) {
      out.col(k) = signal.y.col(static_cast<Eigen::Index>(t.size() - 1));
      continue;
    }
    while (j + 1 < t.size() && t[j + 1] < tk) ++j;
    const double a = (tk - t[j]) / (t[j + 1] - t[j]);
    out.col(k) = (1.0 - a) * signal.y.col(static_cast<Eigen::Index>(j)) +
                 a * signal.y.col(static_cast<Eigen::Index>(j + 1));
  }
  return out;
}

int grid_points(const ReferenceSignal& signal, double dt) {
  return static_cast<int>(std::floor((signal.t.back() - signal.t.front()) / dt + 1e-9)) + 1;
}

}  // namespace cablecue::formats
