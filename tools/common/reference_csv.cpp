#include "reference_csv.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace cablecue::tools {

namespace {

constexpr const char* kHeader = "t,f_x,f_y,f_z,omega_x,omega_y,omega_z";

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

bool parse_double(const std::string& text, double& out) {
  const std::string s = trim(text);
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && ptr == end;
}

}  // namespace

bool read_reference_csv(const std::filesystem::path& path, ReferenceSignal& signal,
                        std::string& error) {
  std::ifstream in(path);
  if (!in) {
    error = path.string() + ": cannot open the reference file";
    return false;
  }
  signal = ReferenceSignal{};
  signal.source = path.string();
  std::vector<double> values;
  std::string line;
  int line_no = 0;
  bool header_seen = false;
  auto fail = [&](const std::string& what) {
    error = path.string() + ":" + std::to_string(line_no) + ": " + what;
    return false;
  };
  while (std::getline(in, line)) {
    ++line_no;
    const std::string l = trim(line);
    if (l.empty() || l[0] == '#') continue;
    if (!header_seen) {
      if (l != kHeader)
        return fail(std::string("expected the header '") + kHeader + "', got '" + l + "'");
      header_seen = true;
      continue;
    }
    std::stringstream ss(l);
    std::string field;
    double row[7];
    int n = 0;
    while (std::getline(ss, field, ',')) {
      if (n >= 7) return fail("expected 7 fields, got more");
      if (!parse_double(field, row[n]) || !std::isfinite(row[n]))
        return fail("field " + std::to_string(n + 1) + ": expected a finite number, got '" +
                    trim(field) + "'");
      ++n;
    }
    if (n != 7) return fail("expected 7 fields, got " + std::to_string(n));
    if (!signal.t.empty() && !(row[0] > signal.t.back()))
      return fail("t must increase: " + std::to_string(row[0]) + " after " +
                  std::to_string(signal.t.back()));
    for (int i = 1; i < 7; ++i) {
      const double bound = i <= 3 ? 100.0 : 20.0;  // m/s², rad/s: far beyond any vehicle
      if (std::abs(row[i]) > bound)
        return fail("field " + std::to_string(i + 1) + ": expected |value| <= " +
                    std::to_string(static_cast<int>(bound)) + ", got " + std::to_string(row[i]));
    }
    signal.t.push_back(row[0]);
    values.insert(values.end(), row + 1, row + 7);
  }
  if (!header_seen) return fail("no header line");
  if (signal.t.empty()) return fail("no samples");
  signal.y = Eigen::Map<const ReferenceHorizon>(values.data(), kNy,
                                                static_cast<Eigen::Index>(signal.t.size()));
  return true;
}

ReferenceHorizon resample(const ReferenceSignal& signal, double t0, double dt, int count) {
  ReferenceHorizon out(kNy, count);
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

bool write_reference_csv(const std::filesystem::path& path, const std::vector<double>& t,
                         const ReferenceHorizon& y, const std::string& comment,
                         std::string& error) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) {
    error = path.string() + ": cannot write";
    return false;
  }
  if (!comment.empty()) std::fprintf(f, "# %s\n", comment.c_str());
  std::fprintf(f, "%s\n", kHeader);
  for (std::size_t k = 0; k < t.size(); ++k) {
    const auto c = y.col(static_cast<Eigen::Index>(k));
    std::fprintf(f, "%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", t[k], c(0), c(1), c(2), c(3), c(4),
                 c(5));
  }
  const bool ok = std::fclose(f) == 0;
  if (!ok) error = path.string() + ": write failed";
  return ok;
}

}  // namespace cablecue::tools
