#include "maneuver/maneuver_cli.hpp"

// GCC 12 reports a false -Wnull-dereference inside CLI11's string splitting once inlined.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <CLI/CLI.hpp>
#pragma GCC diagnostic pop
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <ostream>
#include <string>

#include "maneuver/maneuver.hpp"

#ifndef CABLECUE_VERSION
#define CABLECUE_VERSION "unknown"
#endif

namespace cablecue::maneuver {

namespace {

constexpr const char* kProgram = "cablecue-maneuver";

int usage_error(std::ostream& err, const std::string& message) {
  err << kProgram << ": error: " << message << "\n"
      << "Run with --help for more information.\n";
  return kExitUsage;
}

void print_catalogue(std::ostream& out, std::optional<VehicleType> only) {
  for (const VehicleType v : {VehicleType::kCar, VehicleType::kHelicopter}) {
    if (only && *only != v) continue;
    out << to_string(v) << " scenarios (name, default duration, minimum duration):\n";
    for (const auto& s : scenarios()) {
      if (s.vehicle != v) continue;
      std::array<char, 64> buf{};
      std::snprintf(buf.data(), buf.size(), "  %-20s %5.0f s  (>= %3.0f s)  ",
                    std::string(s.name).c_str(), s.default_duration_s, minimum_duration(s));
      out << buf.data() << s.summary << '\n';
    }
  }
}

}  // namespace

int run_maneuver_cli(int argc, const char* const* argv, std::ostream& out, std::ostream& err) {
  CLI::App app{
      "Generates typical car and helicopter maneuvers as reference signals (specific force and\n"
      "angular velocity in the vehicle's body frame, band-limited to 10 Hz) in the reference\n"
      "CSV format of docs/interfaces.md.",
      kProgram};
  std::string type;
  std::string scenario;
  double duration = 0.0;
  std::string seed_text = "1";
  double rate = 100.0;
  std::string out_path;
  bool list = false;
  app.add_option("--type", type, "Vehicle: car or helicopter")
      ->check(CLI::IsMember({"car", "helicopter"}));
  app.add_option("--scenario", scenario, "Scenario name (see --list), or mix");
  const CLI::Option* duration_option =
      app.add_option("--duration", duration,
                     "Length of the file in s (default: the scenario's; at least its minimum)");
  app.add_option("--seed", seed_text, "Seed of the random parts, 0 ... 2^64-1 (default 1)")
      ->type_name("UINT");
  app.add_option("--rate", rate, "Sampling rate in Hz, 25 ... 1000 (default 100)");
  app.add_option("--out", out_path, "Output CSV file, or - for standard output");
  app.add_flag("--list", list, "List the scenarios (of --type, if given) and exit");
  app.set_version_flag("--version", CABLECUE_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e, out, err);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e, out, err);
  } catch (const CLI::ParseError& e) {
    return usage_error(err, e.what());
  }

  const std::optional<VehicleType> vehicle = parse_vehicle(type);
  if (list) {
    print_catalogue(out, vehicle);
    return kExitOk;
  }
  if (!vehicle) return usage_error(err, "--type is required (car or helicopter)");
  if (scenario.empty()) return usage_error(err, "--scenario is required (see --list)");
  if (out_path.empty()) return usage_error(err, "--out is required (a file name, or -)");

  // Parsed here: CLI11 would wrap "-3" or 2^70 into some unsigned value.
  std::uint64_t seed = 0;
  const char* seed_end = seed_text.data() + seed_text.size();
  const auto [seed_ptr, seed_error] = std::from_chars(seed_text.data(), seed_end, seed);
  if (seed_text.empty() || seed_error != std::errc() || seed_ptr != seed_end) {
    return usage_error(err, "--seed must be an integer in 0 ... 2^64-1, got '" + seed_text + "'");
  }

  ManeuverRequest request;
  request.vehicle = *vehicle;
  request.scenario = scenario;
  if (duration_option->count() > 0) request.duration_s = duration;
  request.seed = seed;
  request.rate_hz = rate;
  Maneuver maneuver;
  const ManeuverResult result = generate_maneuver(request, maneuver);
  if (result.status != ManeuverStatus::kOk) return usage_error(err, result.message);

  maneuver.signal.comments = describe(request, maneuver);
  if (out_path == "-") {
    formats::write_reference_csv(out, maneuver.signal);
    return out.good() ? kExitOk : kExitIoError;
  }
  std::ofstream file(out_path);
  if (!file) {
    err << kProgram << ": error: cannot open '" << out_path << "' for writing\n";
    return kExitIoError;
  }
  formats::write_reference_csv(file, maneuver.signal);
  file.close();
  if (!file) {
    err << kProgram << ": error: writing '" << out_path << "' failed\n";
    return kExitIoError;
  }
  out << "wrote " << out_path << ": " << maneuver.signal.t.size() << " samples, "
      << maneuver.signal.t.back() << " s, " << maneuver.segments.size() << " maneuver(s)\n";
  return kExitOk;
}

}  // namespace cablecue::maneuver
