#include "cablecue/daemon/telemetry.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <string_view>

#include "cablecue/platform/clock.hpp"

namespace cablecue::daemon {

namespace {

constexpr std::array<std::string_view, kNy> kOutputNames = {"f_x",     "f_y",     "f_z",
                                                            "omega_x", "omega_y", "omega_z"};
constexpr std::array<std::string_view, kNx> kStateNames = {
    "r_x", "r_y", "r_z", "q_w",     "q_x",     "q_y",    "q_z",
    "v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z"};
constexpr std::array<std::string_view, kNu> kCableNames = {"1", "2", "3", "4", "5", "6", "7", "8"};
constexpr char kBinaryMagic[8] = {'C', 'C', 'T', 'E', 'L', 'E', 'M', '1'};
constexpr std::size_t kBinaryHeaderBytes = 16;

// The one list of fields: visit(record, f) calls f(prefix, suffix, value) for every column in
// order (suffix empty for scalars).
template <class F>
void visit(const TelemetryRecord& r, F&& f) {
  auto array = [&](std::string_view prefix, const auto& names, const auto& values) {
    for (std::size_t i = 0; i < values.size(); ++i) f(prefix, names[i], values[i]);
  };
  f("cycle", "", r.cycle);
  f("time_s", "", r.time_s);
  f("daemon_state", "", r.daemon_state);
  f("fault_code", "", r.fault_code);
  f("period_us", "", r.period_us);
  f("wakeup_latency_us", "", r.wakeup_latency_us);
  f("feedback_latency_us", "", r.feedback_latency_us);
  f("cycle_time_us", "", r.cycle_time_us);
  f("overruns", "", r.overruns);
  f("bus_us", "", r.bus_us);
  f("estimate_us", "", r.estimate_us);
  f("feedback_us", "", r.feedback_us);
  f("send_us", "", r.send_us);
  f("preparation_us", "", r.preparation_us);
  f("reference_source", "", r.reference_source);
  f("reference_phase", "", r.reference_phase);
  f("reference_sequence", "", r.reference_sequence);
  f("reference_age_s", "", r.reference_age_s);
  f("reference_gain", "", r.reference_gain);
  array("ref_", kOutputNames, r.reference);
  array("y_", kOutputNames, r.output);
  array("perceived_ref_", kOutputNames, r.perceived_reference);
  array("perceived_y_", kOutputNames, r.perceived_output);
  array("x_", kStateNames, r.estimated_state);
  f("estimator_residual", "", r.estimator_residual);
  f("estimator_rate_residual", "", r.estimator_rate_residual);
  f("estimator_mismatch_max", "", r.estimator_mismatch_max);
  f("estimator_faults", "", r.estimator_faults);
  array("u_cmd_", kCableNames, r.force_commanded_N);
  array("u_meas_", kCableNames, r.force_measured_N);
  array("torque_", kCableNames, r.torque_setpoint_Nm);
  f("qp_status", "", r.qp_status);
  f("qp_iterations", "", r.qp_iterations);
  f("qp_fallback", "", r.qp_fallback);
}

std::string local_stamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char text[32];
  std::strftime(text, sizeof(text), "%Y%m%d-%H%M%S", &tm);
  return text;
}

void bump(std::atomic<std::uint64_t>& c) {
  c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
}

}  // namespace

const std::vector<std::string>& telemetry_field_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    visit(TelemetryRecord{}, [&](std::string_view prefix, std::string_view suffix, auto) {
      n.push_back(std::string(prefix) + std::string(suffix));
    });
    return n;
  }();
  return names;
}

std::string telemetry_csv_header() {
  std::string header;
  for (const auto& name : telemetry_field_names()) {
    if (!header.empty()) header += ',';
    header += name;
  }
  return header;
}

std::size_t format_telemetry_csv(const TelemetryRecord& record, char* buffer, std::size_t size) {
  char* p = buffer;
  char* const end = buffer + size;
  bool ok = true;
  bool first = true;
  visit(record, [&](std::string_view, std::string_view, auto value) {
    if (!ok) return;
    if (!first) {
      if (p == end) {
        ok = false;
        return;
      }
      *p++ = ',';
    }
    first = false;
    const auto r = std::to_chars(p, end, value);
    if (r.ec != std::errc()) {
      ok = false;
      return;
    }
    p = r.ptr;
  });
  return ok ? static_cast<std::size_t>(p - buffer) : 0;
}

nlohmann::json telemetry_json(const TelemetryRecord& record) {
  nlohmann::json j = nlohmann::json::object();
  visit(record, [&](std::string_view prefix, std::string_view suffix, auto value) {
    std::string key(prefix);
    key += suffix;
    if constexpr (std::is_floating_point_v<decltype(value)>) {
      // JSON has no NaN or infinity: send null rather than invalid JSON.
      if (!std::isfinite(value)) {
        j[key] = nullptr;
        return;
      }
    }
    j[key] = value;
  });
  return j;
}

bool read_telemetry_binary(const std::filesystem::path& path, std::vector<TelemetryRecord>& out,
                           std::string& error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = path.string() + ": cannot open";
    return false;
  }
  char header[kBinaryHeaderBytes];
  if (!in.read(header, sizeof(header)) || std::memcmp(header, kBinaryMagic, 8) != 0) {
    error = path.string() + ": not a cablecue binary telemetry log";
    return false;
  }
  std::uint32_t size = 0, version = 0;
  std::memcpy(&size, header + 8, 4);
  std::memcpy(&version, header + 12, 4);
  if (size != sizeof(TelemetryRecord) || version != TelemetryRecord::kVersion) {
    error = path.string() + ": record size " + std::to_string(size) + " version " +
            std::to_string(version) + ", expected " + std::to_string(sizeof(TelemetryRecord)) +
            " version " + std::to_string(TelemetryRecord::kVersion);
    return false;
  }
  out.clear();
  TelemetryRecord r;
  while (in.read(reinterpret_cast<char*>(&r), sizeof(r))) out.push_back(r);
  if (in.gcount() != 0) {
    error = path.string() + ": truncated record at the end";
    return false;
  }
  return true;
}

void to_json(nlohmann::json& j, const TelemetryCounters& c) {
  j = {{"pushed", c.pushed},
       {"dropped", c.dropped},
       {"written", c.written},
       {"streamed", c.streamed},
       {"files_opened", c.files_opened},
       {"files_deleted", c.files_deleted},
       {"write_errors", c.write_errors},
       {"stream_errors", c.stream_errors}};
}

TelemetryWriter::TelemetryWriter(TelemetrySettings settings)
    : settings_(std::move(settings)), ring_(std::max<std::size_t>(settings_.ring_capacity, 2)) {}

TelemetryWriter::~TelemetryWriter() {
  stop();
}

bool TelemetryWriter::push(const TelemetryRecord& record) noexcept {
  if (!ring_.push(record)) return false;
  bump(pushed_);
  return true;
}

void TelemetryWriter::commit() noexcept {
  ring_.commit();
  bump(pushed_);
}

bool TelemetryWriter::start(std::string& error) {
  if (running()) {
    error = "telemetry writer already running";
    return false;
  }
  error = validate(settings_);
  if (!error.empty()) return false;
  if (settings_.log_enabled) {
    std::error_code ec;
    if (!std::filesystem::exists(settings_.directory, ec)) {
      std::filesystem::create_directories(settings_.directory, ec);
      if (!ec)
        std::filesystem::permissions(settings_.directory, std::filesystem::perms(0750),
                                     std::filesystem::perm_options::replace, ec);
    }
    if (ec || !std::filesystem::is_directory(settings_.directory)) {
      error = settings_.directory.string() + ": cannot create the telemetry directory" +
              (ec ? ": " + ec.message() : std::string());
      return false;
    }
  }
  if (settings_.stream_enabled) {
    stream_fd_ = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (stream_fd_ < 0) {
      error = std::string("telemetry stream: socket: ") + std::strerror(errno);
      return false;
    }
  }
  buffer_.resize(256 * 1024);
  buffered_ = 0;
  run_stamp_ = local_stamp();
  file_index_ = 0;
  stop_requested_.store(false);
  thread_ = std::thread([this] { run(); });
  pthread_setname_np(thread_.native_handle(), "cc-telemetry");
  return true;
}

void TelemetryWriter::stop() {
  if (thread_.joinable()) {
    stop_requested_.store(true);
    thread_.join();
  }
  if (stream_fd_ >= 0) close(stream_fd_);
  stream_fd_ = -1;
}

void TelemetryWriter::run() {
  const auto poll = std::chrono::duration<double>(settings_.poll_interval_s);
  last_flush_ns_ = platform::monotonic_ns();
  while (!stop_requested_.load(std::memory_order_acquire)) {
    drain();
    if (static_cast<double>(platform::monotonic_ns() - last_flush_ns_) * 1e-9 >=
        settings_.flush_interval_s)
      flush();
    std::this_thread::sleep_for(poll);
  }
  drain();
  close_file();
}

void TelemetryWriter::drain() {
  TelemetryRecord record;
  while (ring_.pop(record)) {
    ++records_seen_;
    if (settings_.log_enabled) {
      if (write_record(record))
        bump(written_);
      else
        bump(write_errors_);
    }
    if (stream_fd_ >= 0 && records_seen_ % static_cast<std::uint64_t>(settings_.stream_every) == 0)
      stream(record);
  }
}

bool TelemetryWriter::write_record(const TelemetryRecord& record) {
  char row[8192];
  const char* bytes = row;
  std::size_t length = 0;
  if (settings_.format == TelemetryFormat::kCsv) {
    length = format_telemetry_csv(record, row, sizeof(row) - 1);
    if (length == 0) return false;
    row[length++] = '\n';
  } else {
    bytes = reinterpret_cast<const char*>(&record);
    length = sizeof(record);
  }
  if (file_fd_ < 0 || file_bytes_ + length > settings_.max_file_bytes) {
    close_file();
    if (!open_next_file()) return false;
  }
  if (buffered_ + length > buffer_.size()) flush();
  std::memcpy(buffer_.data() + buffered_, bytes, length);
  buffered_ += length;
  file_bytes_ += length;
  return true;
}

bool TelemetryWriter::open_next_file() {
  const char* extension = settings_.format == TelemetryFormat::kCsv ? ".csv" : ".bin";
  std::filesystem::path path;
  for (int attempt = 0; attempt < 100 && file_fd_ < 0; ++attempt) {
    char index[16];
    std::snprintf(index, sizeof(index), "%04d", ++file_index_);
    path =
        settings_.directory / (settings_.file_prefix + "-" + run_stamp_ + "-" + index + extension);
    // Never world-accessible: 0640 whatever the umask, and never an existing file.
    file_fd_ = open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0640);
    if (file_fd_ < 0 && errno != EEXIST) break;
  }
  if (file_fd_ < 0) return false;
  fchmod(file_fd_, 0640);
  bump(files_opened_);
  file_bytes_ = 0;
  if (settings_.format == TelemetryFormat::kCsv) {
    const std::string header = telemetry_csv_header() + "\n";
    std::memcpy(buffer_.data() + buffered_, header.data(), header.size());
    buffered_ += header.size();
    file_bytes_ = header.size();
  } else {
    char header[kBinaryHeaderBytes];
    const std::uint32_t size = sizeof(TelemetryRecord), version = TelemetryRecord::kVersion;
    std::memcpy(header, kBinaryMagic, 8);
    std::memcpy(header + 8, &size, 4);
    std::memcpy(header + 12, &version, 4);
    std::memcpy(buffer_.data() + buffered_, header, sizeof(header));
    buffered_ += sizeof(header);
    file_bytes_ = sizeof(header);
  }
  std::lock_guard lock(files_mutex_);
  files_.push_back(path);
  while (settings_.max_files > 0 && files_.size() > static_cast<std::size_t>(settings_.max_files)) {
    std::error_code ec;
    if (std::filesystem::remove(files_.front(), ec)) bump(files_deleted_);
    files_.erase(files_.begin());
  }
  return true;
}

void TelemetryWriter::flush() {
  last_flush_ns_ = platform::monotonic_ns();
  std::size_t done = 0;
  while (file_fd_ >= 0 && done < buffered_) {
    const ssize_t n = write(file_fd_, buffer_.data() + done, buffered_ - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      bump(write_errors_);
      break;
    }
    done += static_cast<std::size_t>(n);
  }
  buffered_ = 0;
}

void TelemetryWriter::close_file() {
  flush();
  if (file_fd_ >= 0) close(file_fd_);
  file_fd_ = -1;
}

void TelemetryWriter::stream(const TelemetryRecord& record) {
  const std::string text = telemetry_json(record).dump();
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(settings_.stream_port);
  inet_pton(AF_INET, settings_.stream_address.c_str(), &to.sin_addr);
  const ssize_t n = sendto(stream_fd_, text.data(), text.size(), 0,
                           reinterpret_cast<const sockaddr*>(&to), sizeof(to));
  if (n == static_cast<ssize_t>(text.size()))
    bump(streamed_);
  else
    bump(stream_errors_);
}

TelemetryCounters TelemetryWriter::counters() const noexcept {
  constexpr auto r = std::memory_order_relaxed;
  TelemetryCounters c;
  c.pushed = pushed_.load(r);
  c.dropped = ring_.dropped();
  c.written = written_.load(r);
  c.streamed = streamed_.load(r);
  c.files_opened = files_opened_.load(r);
  c.files_deleted = files_deleted_.load(r);
  c.write_errors = write_errors_.load(r);
  c.stream_errors = stream_errors_.load(r);
  return c;
}

std::vector<std::filesystem::path> TelemetryWriter::files() const {
  std::lock_guard lock(files_mutex_);
  return files_;
}

}  // namespace cablecue::daemon
