#include "status_view.hpp"

#include <cstdio>
#include <string>

namespace cablecue::tools {
namespace {

using nlohmann::json;

std::string text(const json& j, const char* key, const char* fallback = "-") {
  if (!j.is_object() || !j.contains(key) || j[key].is_null()) return fallback;
  const json& v = j[key];
  return v.is_string() ? v.get<std::string>() : v.dump();
}

double number(const json& j, const char* key, double fallback = 0.0) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_number()) return fallback;
  return j[key].get<double>();
}

bool flag(const json& j, const char* key) {
  return j.is_object() && j.contains(key) && j[key].is_boolean() && j[key].get<bool>();
}

std::string format(const char* fmt, double a) {
  char b[64];
  std::snprintf(b, sizeof(b), fmt, a);
  return b;
}

void line(std::string& out, const char* label, const std::string& value) {
  char b[32];
  std::snprintf(b, sizeof(b), "%-11s", label);
  out += b;
  out += value;
  out += '\n';
}

}  // namespace

std::string status_report(const json& s) {
  std::string out;
  std::string state = text(s, "state", "unknown");
  if (s.contains("cycle") && s["cycle"].is_number())
    state += "  (cycle " + text(s, "cycle") + format(", %.1f s)", number(s, "time_s"));
  line(out, "state", state);
  const json fault = s.value("fault", json());
  if (fault.is_object()) {
    line(out, "fault",
         text(fault, "cause") + " (source " + text(fault, "source") + ", code " +
             text(fault, "code") + ", cycle " + text(fault, "cycle") + "), reaction " +
             text(fault, "reaction"));
    if (fault.contains("action") && fault["action"].is_string())
      line(out, "", "to clear it: " + fault["action"].get<std::string>());
  } else {
    line(out, "fault", "none");
  }
  if (s.contains("reference")) {
    const json& r = s["reference"];
    line(out, "reference",
         text(r, "source") + ", " + text(r, "phase") + format(", gain %.2f", number(r, "gain")) +
             (flag(r, "stale") ? ", stale" : ""));
    const json input = r.value("input", json());
    if (input.is_object() && input.contains("session")) {
      const json& session = input["session"];
      std::string v = !flag(session, "open")          ? "no run"
                      : session["sender"].is_string() ? session["sender"].get<std::string>()
                                                      : "none yet";
      const double foreign = number(input.value("rejected", json()), "foreign_sender");
      const double limited = number(input, "rate_limited");
      if (foreign > 0 || limited > 0)
        v += format(" (refused: %.0f foreign,", foreign) + format(" %.0f rate-limited)", limited);
      line(out, "sender", v);
    }
  }
  if (s.contains("estimator")) {
    const json& e = s["estimator"];
    std::string v = text(e, "status") + format(", residual %.3f mm", 1e3 * number(e, "residual_m"));
    if (!flag(e, "calibrated")) v += ", not calibrated";
    line(out, "estimate", v);
  }
  if (s.contains("calibration")) {
    const json& c = s["calibration"];
    line(out, "calibration", text(c, "source") + " (" + text(c, "encoder") + ")");
  }
  if (s.contains("bus")) line(out, "bus", text(s["bus"], "state"));
  if (s.contains("drives") && s["drives"].is_array() && !s["drives"].empty()) {
    char b[160];
    std::snprintf(b, sizeof(b), "%-5s %-24s %-16s %11s %9s  %s\n", "node", "power", "nmt",
                  "torque Nm", "force N", "faults");
    out += b;
    for (const json& d : s["drives"]) {
      std::string faults;
      const auto add = [&](const char* name) {
        if (flag(d, name)) faults += faults.empty() ? name : std::string(", ") + name;
      };
      add("heartbeat_lost");
      add("pdo_timeout");
      if (flag(d, "emcy_active")) {
        char code[16];
        std::snprintf(code, sizeof(code), "0x%04X",
                      static_cast<unsigned>(number(d, "emcy_code")) & 0xFFFFu);
        faults += (faults.empty() ? "emcy " : ", emcy ") + std::string(code);
      }
      std::snprintf(b, sizeof(b), "%-5s %-24s %-16s %10.1f %9.0f  %s\n", text(d, "node").c_str(),
                    text(d, "power").c_str(), text(d, "nmt").c_str(),
                    number(d, "torque_setpoint_Nm"), number(d, "cable_force_N"),
                    faults.empty() ? "-" : faults.c_str());
      out += b;
    }
  }
  return out;
}

}  // namespace cablecue::tools
