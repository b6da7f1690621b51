#include "cablecue/daemon/calibration_store.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>

#include <nlohmann/json.hpp>

namespace cablecue::daemon {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

constexpr const char* kFormat = "cablecue-calibration";
constexpr int kVersion = 1;
constexpr std::array<const char*, 8> kKeys = {"format",         "version",     "machine_hash",
                                              "length_offset_m", "angle_offset_rad",
                                              "winding_sign",   "tension_N",   "pose"};

class Fnv1a {
 public:
  void add(double value) {
    char text[40];
    const int n = std::snprintf(text, sizeof text, "%.17g;", value);
    for (int i = 0; i < n; ++i) {
      hash_ ^= static_cast<unsigned char>(text[i]);
      hash_ *= 0x100000001b3ULL;
    }
  }
  std::uint64_t value() const { return hash_; }

 private:
  std::uint64_t hash_ = 0xcbf29ce484222325ULL;
};

std::string system_error(const std::string& what, const fs::path& path) {
  return what + " " + path.string() + ": " + std::strerror(errno);
}

CalibrationLoadResult fail(CalibrationLoadStatus status, std::string message) {
  CalibrationLoadResult r;
  r.status = status;
  r.message = std::move(message);
  return r;
}

std::string type_of(const json& v) {
  if (v.is_array()) return "an array of " + std::to_string(v.size());
  if (v.is_number()) return v.dump();
  return v.type_name();
}

/// `key` as `n` finite numbers into out; else the message.
template <class Vector>
std::string read_vector(const json& doc, const char* key, Vector& out) {
  const json& v = doc.at(key);
  const auto n = static_cast<std::size_t>(out.size());
  if (!v.is_array() || v.size() != n)
    return std::string("key '") + key + "': expected an array of " + std::to_string(n) +
           " numbers, got " + type_of(v);
  for (std::size_t i = 0; i < n; ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
      return std::string("key '") + key + "'[" + std::to_string(i) +
             "]: expected a finite number, got " + type_of(v[i]);
    out(static_cast<Eigen::Index>(i)) = v[i].get<double>();
  }
  return {};
}

json array_of(const Eigen::Ref<const Eigen::VectorXd>& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

bool write_all(int fd, const std::string& text) {
  const char* p = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  return true;
}

}  // namespace

std::uint64_t machine_hash(const MachineParameters& m) {
  Fnv1a h;
  for (Eigen::Index i = 0; i < m.outlets.size(); ++i) h.add(m.outlets.data()[i]);
  for (Eigen::Index i = 0; i < m.anchors.size(); ++i) h.add(m.anchors.data()[i]);
  const WinchParameters& w = m.winch;
  for (double v : {w.drum_radius, w.gear_ratio, w.rated_torque, w.max_torque, w.motor_inertia,
                   w.drum_inertia, w.viscous_friction, w.coulomb_friction,
                   w.encoder_counts_per_rev})
    h.add(v);
  h.add(m.cable.axial_stiffness);
  return h.value();
}

std::string machine_hash_text(std::uint64_t hash) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(hash));
  return text;
}

const char* to_string(CalibrationLoadStatus status) {
  switch (status) {
    case CalibrationLoadStatus::kOk:
      return "ok";
    case CalibrationLoadStatus::kMissing:
      return "missing";
    case CalibrationLoadStatus::kUnreadable:
      return "unreadable";
    case CalibrationLoadStatus::kMalformed:
      return "malformed";
    case CalibrationLoadStatus::kOtherMachine:
      return "other machine";
  }
  return "unknown";
}

fs::path calibration_file(const fs::path& directory) {
  return directory / kCalibrationFileName;
}

std::string calibration_json(const StoredCalibration& c) {
  json j;
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["machine_hash"] = machine_hash_text(c.machine_hash);
  j["length_offset_m"] = array_of(c.calibration.length_offset);
  j["angle_offset_rad"] = array_of(c.calibration.angle_offset);
  j["winding_sign"] = array_of(c.calibration.winding_sign);
  j["tension_N"] = array_of(c.tensions);
  j["pose"] = array_of(c.pose);
  // nlohmann prints doubles round-trip exactly.
  return j.dump(2) + "\n";
}

CalibrationLoadResult parse_calibration(const std::string& text, std::uint64_t expected_hash) {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::exception& e) {
    return fail(CalibrationLoadStatus::kMalformed, std::string("not JSON: ") + e.what());
  }
  if (!doc.is_object())
    return fail(CalibrationLoadStatus::kMalformed, "expected a JSON object, got " + type_of(doc));
  for (const auto& item : doc.items()) {
    bool known = false;
    for (const char* k : kKeys) known = known || item.key() == k;
    if (!known) return fail(CalibrationLoadStatus::kMalformed, "unknown key '" + item.key() + "'");
  }
  for (const char* k : kKeys)
    if (!doc.contains(k))
      return fail(CalibrationLoadStatus::kMalformed, std::string("missing key '") + k + "'");
  if (doc["format"] != kFormat)
    return fail(CalibrationLoadStatus::kMalformed, std::string("key 'format': expected \"") +
                                                       kFormat + "\", got " + doc["format"].dump());
  if (!doc["version"].is_number_integer() || doc["version"].get<long long>() != kVersion)
    return fail(CalibrationLoadStatus::kMalformed,
                "key 'version': expected 1, got " + doc["version"].dump());
  const json& hash = doc["machine_hash"];
  if (!hash.is_string() || hash.get<std::string>().size() != 16 ||
      hash.get<std::string>().find_first_not_of("0123456789abcdef") != std::string::npos)
    return fail(CalibrationLoadStatus::kMalformed,
                "key 'machine_hash': expected 16 hex digits, got " + hash.dump());
  StoredCalibration c;
  c.machine_hash = std::stoull(hash.get<std::string>(), nullptr, 16);
  for (const std::string& e :
       {read_vector(doc, "length_offset_m", c.calibration.length_offset),
        read_vector(doc, "angle_offset_rad", c.calibration.angle_offset),
        read_vector(doc, "winding_sign", c.calibration.winding_sign),
        read_vector(doc, "tension_N", c.tensions), read_vector(doc, "pose", c.pose)})
    if (!e.empty()) return fail(CalibrationLoadStatus::kMalformed, e);
  if (!is_valid(c.calibration))
    return fail(CalibrationLoadStatus::kMalformed,
                "length_offset_m: expected lengths > 0 and winding_sign: expected ±1 each");
  if (!(c.tensions.minCoeff() > 0.0))
    return fail(CalibrationLoadStatus::kMalformed, "tension_N: expected tensions > 0 N each");
  const double qn = c.pose.segment<4>(idx::kQuaternion).norm();
  if (std::abs(qn - 1.0) > 1e-9)
    return fail(CalibrationLoadStatus::kMalformed,
                "pose[3..6]: expected a unit quaternion, got norm " + std::to_string(qn));
  if (c.machine_hash != expected_hash)
    return fail(CalibrationLoadStatus::kOtherMachine,
                "machine hash " + machine_hash_text(c.machine_hash) +
                    " is not the configuration's " + machine_hash_text(expected_hash) +
                    " (geometry, winch or cable parameters changed)");
  CalibrationLoadResult r;
  r.status = CalibrationLoadStatus::kOk;
  r.value = c;
  return r;
}

CalibrationLoadResult load_calibration(const fs::path& directory,
                                       const MachineParameters& machine) {
  const fs::path path = calibration_file(directory);
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (st.type() == fs::file_type::not_found)
    return fail(CalibrationLoadStatus::kMissing, path.string() + ": no such file");
  if (ec) return fail(CalibrationLoadStatus::kUnreadable, path.string() + ": " + ec.message());
  if (st.type() != fs::file_type::regular)
    return fail(CalibrationLoadStatus::kUnreadable, path.string() + ": not a regular file");
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) return fail(CalibrationLoadStatus::kUnreadable, path.string() + ": " + ec.message());
  if (size > kMaxCalibrationFileBytes)
    return fail(CalibrationLoadStatus::kUnreadable,
                path.string() + ": " + std::to_string(size) + " bytes, more than " +
                    std::to_string(kMaxCalibrationFileBytes));
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail(CalibrationLoadStatus::kUnreadable, system_error("cannot open", path));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return fail(CalibrationLoadStatus::kUnreadable, system_error("cannot read", path));
  CalibrationLoadResult r = parse_calibration(text.str(), machine_hash(machine));
  if (r.status != CalibrationLoadStatus::kOk) r.message = path.string() + ": " + r.message;
  return r;
}

bool usable_at_start(const CalibrationLoadResult& loaded, config::EncoderKind encoder,
                     std::string& why) {
  if (loaded.status == CalibrationLoadStatus::kMissing) {
    why = "no stored calibration (" + loaded.message + ")";
    return false;
  }
  if (loaded.status != CalibrationLoadStatus::kOk) {
    why = std::string("stored calibration not used, ") + to_string(loaded.status) + ": " +
          loaded.message;
    return false;
  }
  if (encoder == config::EncoderKind::kIncremental) {
    why = "stored calibration not used: daemon.calibration.encoder is incremental (the counts "
          "restart at power-up)";
    return false;
  }
  why.clear();
  return true;
}

bool store_calibration(const fs::path& directory, const StoredCalibration& c,
                       std::string& error) {
  std::error_code ec;
  if (!fs::exists(directory, ec)) {
    fs::create_directories(directory, ec);
    if (ec) {
      error = "cannot create " + directory.string() + ": " + ec.message();
      return false;
    }
    fs::permissions(directory, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec,
                    ec);
  }
  const fs::path path = calibration_file(directory);
  const fs::path temporary = directory / (std::string(kCalibrationFileName) + ".tmp");
  const std::string text = calibration_json(c);
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (fd < 0) {
    error = system_error("cannot create", temporary);
    return false;
  }
  if (!write_all(fd, text) || ::fsync(fd) != 0) {
    error = system_error("cannot write", temporary);
    ::close(fd);
    ::unlink(temporary.c_str());
    return false;
  }
  if (::close(fd) != 0) {
    error = system_error("cannot close", temporary);
    ::unlink(temporary.c_str());
    return false;
  }
  if (::rename(temporary.c_str(), path.c_str()) != 0) {
    error = system_error("cannot rename to " + path.string() + ":", temporary);
    ::unlink(temporary.c_str());
    return false;
  }
  const int dir = ::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir < 0 || ::fsync(dir) != 0) {
    error = system_error("cannot sync the directory", directory);
    if (dir >= 0) ::close(dir);
    return false;
  }
  ::close(dir);
  return true;
}

}  // namespace cablecue::daemon
