#include "cablecue/daemon/reference_input.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <numbers>

#include "cablecue/formats/reference_csv.hpp"
#include "cablecue/platform/clock.hpp"

namespace cablecue::daemon {

namespace {

void bump(std::atomic<std::uint64_t>& counter) {
  counter.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace

std::uint64_t ReferenceInputCounters::rejected_total() const {
  std::uint64_t total = 0;
  for (auto r : rejected) total += r;
  return total;
}

void to_json(nlohmann::json& j, const ReferenceInputCounters& c) {
  nlohmann::json rejected = nlohmann::json::object();
  for (int i = 1; i < kDatagramStatusCount; ++i)
    rejected[to_string(static_cast<DatagramStatus>(i))] = c.rejected[static_cast<std::size_t>(i)];
  j = {{"received", c.received},
       {"accepted", c.accepted},
       {"refused_sender", c.refused_sender},
       {"rate_limited", c.rate_limited},
       {"receive_errors", c.receive_errors},
       {"stale_events", c.stale_events},
       {"rejected", rejected}};
  nlohmann::json senders = nlohmann::json::array();
  for (int i = 0; i < c.sender_count; ++i) {
    const SenderCounts& s = c.senders[static_cast<std::size_t>(i)];
    senders.push_back({{"sender", format_sender(s.sender)},
                       {"received", s.received},
                       {"accepted", s.accepted},
                       {"rate_limited", s.rate_limited},
                       {"rejected", s.rejected}});
  }
  j["senders"] = std::move(senders);
  j["session"] = {{"open", c.session_open},
                  {"sender", c.session_sender != 0 ? nlohmann::json(format_sender(c.session_sender))
                                                   : nlohmann::json(nullptr)},
                  {"sessions", c.sessions},
                  {"timeouts", c.session_timeouts}};
}

ReferenceInput::ReferenceInput(ReferenceInputSettings settings)
    : settings_(std::move(settings)),
      senders_(settings_.rate_limit_hz, settings_.rate_burst),
      frames_(std::make_unique<TripleBuffer<ReferenceFrame>>()) {}

ReferenceInput::~ReferenceInput() {
  stop();
}

bool ReferenceInput::start(std::string& error) {
  if (running()) {
    error = "reference input already running";
    return false;
  }
  error = validate(settings_);
  if (!error.empty()) return false;
  allowed_.clear();
  for (const auto& sender : settings_.allowed_senders) {
    AllowedNetwork n{};
    config::parse_ipv4_network(sender, n.address, n.mask);
    allowed_.push_back(n);
  }
  fixed_owner_ = 0;
  if (!settings_.session_sender.empty()) {
    std::uint32_t address = 0;
    std::uint16_t port = 0;
    config::parse_ipv4_endpoint(settings_.session_sender, address, port);
    fixed_owner_ = sender_key(address, port);
  }
  auto fail = [&](const std::string& what) {
    error = what + ": " + std::strerror(errno);
    if (socket_fd_ >= 0) close(socket_fd_);
    if (wake_fd_ >= 0) close(wake_fd_);
    socket_fd_ = wake_fd_ = -1;
    return false;
  };
  socket_fd_ = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (socket_fd_ < 0) return fail("reference input: socket");
  if (settings_.receive_buffer_bytes > 0)
    setsockopt(socket_fd_, SOL_SOCKET, SO_RCVBUF, &settings_.receive_buffer_bytes,
               sizeof(settings_.receive_buffer_bytes));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(settings_.port);
  inet_pton(AF_INET, settings_.address.c_str(), &addr.sin_addr);
  if (bind(socket_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0)
    return fail("reference input: bind " + settings_.address + ":" +
                std::to_string(settings_.port));
  socklen_t len = sizeof(addr);
  if (getsockname(socket_fd_, reinterpret_cast<sockaddr*>(&addr), &len) != 0)
    return fail("reference input: getsockname");
  bound_port_ = ntohs(addr.sin_port);
  wake_fd_ = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wake_fd_ < 0) return fail("reference input: eventfd");

  if (!receive_buffer_) receive_buffer_ = std::make_unique<std::byte[]>(kDatagramMaxBytes + 1);
  if (!datagram_) datagram_ = std::make_unique<ReferenceDatagram>();
  sequences_ = SequenceTracker(static_cast<std::int64_t>(settings_.sequence_forget_after * 1e9));
  // A key's sequence outlives the time window: a datagram still inside it is never forgotten.
  key_sequences_ = SequenceTracker(static_cast<std::int64_t>(
      (std::max(settings_.sequence_forget_after, settings_.authentication.time_window_s) + 0.1) *
      1e9));
  thread_ = std::thread([this] { receive_loop(); });
  pthread_setname_np(thread_.native_handle(), "cc-refinput");
  return true;
}

void ReferenceInput::stop() {
  if (thread_.joinable()) {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t w = write(wake_fd_, &one, sizeof(one));
    thread_.join();
  }
  if (socket_fd_ >= 0) close(socket_fd_);
  if (wake_fd_ >= 0) close(wake_fd_);
  socket_fd_ = wake_fd_ = -1;
}

void ReferenceInput::receive_loop() {
  pollfd fds[2] = {{socket_fd_, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
  constexpr std::size_t kBufferBytes = kDatagramMaxBytes + 1;
  for (;;) {
    const int r = poll(fds, 2, -1);
    if (r < 0) {
      if (errno == EINTR) continue;
      bump(counters_.receive_errors);
      return;
    }
    if (fds[1].revents != 0) return;
    if ((fds[0].revents & POLLIN) == 0) continue;
    // Drain what is queued, bounded so that a stop request is seen soon under a flood.
    for (int batch = 0; batch < 1024; ++batch) {
      sockaddr_in from{};
      socklen_t from_len = sizeof(from);
      const ssize_t n = recvfrom(socket_fd_, receive_buffer_.get(), kBufferBytes, MSG_TRUNC,
                                 reinterpret_cast<sockaddr*>(&from), &from_len);
      if (n < 0) {
        if (errno == EINTR) continue;
        if (errno != EAGAIN && errno != EWOULDBLOCK) bump(counters_.receive_errors);
        break;
      }
      // A datagram longer than the buffer is reported with its true size (MSG_TRUNC); the
      // parser sees the truncated bytes and rejects the size.
      const std::size_t size = std::min(static_cast<std::size_t>(n), kBufferBytes);
      handle_datagram(size, ntohl(from.sin_addr.s_addr), ntohs(from.sin_port),
                      platform::monotonic_ns());
    }
  }
}

bool ReferenceInput::sender_allowed(std::uint32_t address) const {
  return std::any_of(allowed_.begin(), allowed_.end(),
                     [&](const AllowedNetwork& n) { return (address & n.mask) == n.address; });
}

void ReferenceInput::follow_session(std::int64_t now_ns) noexcept {
  const std::uint64_t word = session_word_.load(std::memory_order_acquire);
  if (word != seen_session_) {  // a run started or ended: its sender is not known yet
    seen_session_ = word;
    owner_ = (word & 1) != 0 ? fixed_owner_ : 0;
    owner_entry_ = -1;
    owner_heard_ns_ = now_ns;
    counters_.session_sender.store(owner_, std::memory_order_relaxed);
  } else if ((word & 1) != 0 && owner_ != 0 && fixed_owner_ == 0 &&
             now_ns - owner_heard_ns_ >
                 static_cast<std::int64_t>(settings_.session_timeout * 1e9)) {
    owner_ = 0;  // silent too long: the next valid sender takes the run's reference
    owner_entry_ = -1;
    bump(counters_.session_timeouts);
    counters_.session_sender.store(0, std::memory_order_relaxed);
  }
}

void ReferenceInput::handle_datagram(std::size_t size, std::uint32_t address, std::uint16_t port,
                                     std::int64_t now_ns) {
  bump(counters_.received);
  if (!sender_allowed(address)) {
    bump(counters_.refused_sender);
    return;
  }
  const SenderKey sender = sender_key(address, port);
  follow_session(now_ns);
  const int entry = senders_.find(sender, now_ns, owner_entry_);
  if (!senders_.take_token(entry)) {
    bump(counters_.rate_limited);
    return;
  }
  // Form and values, the sequence, then the run's session: a bad datagram is named for what is
  // wrong with it, whoever sent it; the sequence is remembered only for what is accepted.
  const bool in_session = (seen_session_ & 1) != 0;
  ReferenceDatagram& d = *datagram_;
  const ReferenceAuthentication& auth = settings_.authentication;
  DatagramStatus status = parse_reference_datagram({receive_buffer_.get(), size}, settings_.bounds,
                                                   d, auth.enabled ? &auth : nullptr,
                                                   auth.enabled ? platform::realtime_ns() : 0);
  // Authenticated: one sequence per key, whatever the port it comes from, so a captured
  // datagram replayed from another socket is old; else one per (address, port).
  SequenceTracker& sequences = auth.enabled ? key_sequences_ : sequences_;
  const std::uint32_t seq_address = auth.enabled ? d.key_id : address;
  const std::uint16_t seq_port = auth.enabled ? 0 : port;
  if (status == DatagramStatus::kAccepted &&
      !sequences.would_accept(seq_address, seq_port, d.sequence, now_ns))
    status = DatagramStatus::kOldSequence;
  if (status == DatagramStatus::kAccepted && in_session && owner_ != 0 && owner_ != sender)
    status = DatagramStatus::kForeignSender;
  if (status == DatagramStatus::kAccepted)
    sequences.accept(seq_address, seq_port, d.sequence, now_ns);
  if (status != DatagramStatus::kAccepted) {
    bump(counters_.rejected[static_cast<std::size_t>(status)]);
    senders_.count_rejected(entry);
    return;
  }
  if (in_session) {
    if (owner_ == 0) {
      owner_ = sender;
      bump(counters_.sessions);
      counters_.session_sender.store(owner_, std::memory_order_relaxed);
    }
    owner_entry_ = entry;
    owner_heard_ns_ = now_ns;
  }
  senders_.count_accepted(entry);
  ReferenceFrame& frame = frames_->write_buffer();
  frame.received_ns = now_ns;
  frame.session = seen_session_;
  frame.sequence = d.sequence;
  frame.sender_t0 = d.t0;
  frame.columns =
      resample_onto_grid(d, settings_.sample_time, frame.samples.data(), kMaxReferenceColumns);
  frames_->publish();
  bump(counters_.accepted);
}

void ReferenceInput::run_session(bool running) noexcept {
  if (running == session_open_) return;
  session_open_ = running;
  if (running) {
    ++session_epoch_;
    was_fresh_ = false;  // what came before the run is not the run's reference going stale
  }
  session_word_.store(session_epoch_ << 1 | (running ? 1u : 0u), std::memory_order_release);
}

ReferenceView ReferenceInput::latest(std::int64_t now_ns) noexcept {
  frames_->update();
  const ReferenceFrame& f = frames_->read_buffer();
  ReferenceView view;
  view.source = ReferenceSource::kUdp;
  const bool of_this_run = !session_open_ || f.session == (session_epoch_ << 1 | 1u);
  if (f.columns > 0 && of_this_run) {
    view.age_s = std::max(0.0, 1e-9 * static_cast<double>(now_ns - f.received_ns));
    const int offset = f.columns > 1
                           ? static_cast<int>(std::min<double>(
                                 f.columns - 1, std::floor(view.age_s / settings_.sample_time)))
                           : 0;
    view.samples = f.samples.data() + kSampleValues * offset;
    view.columns = f.columns - offset;
    view.stale = view.age_s > settings_.stale_timeout;
    view.sequence = f.sequence;
    view.sender_t0 = f.sender_t0;
  }
  if (was_fresh_ && view.stale)
    counters_.stale_events.store(counters_.stale_events.load(std::memory_order_relaxed) + 1,
                                 std::memory_order_relaxed);
  was_fresh_ = !view.stale;
  return view;
}

ReferenceInputCounters ReferenceInput::counters() const noexcept {
  ReferenceInputCounters c;
  constexpr auto r = std::memory_order_relaxed;
  c.received = counters_.received.load(r);
  c.accepted = counters_.accepted.load(r);
  c.refused_sender = counters_.refused_sender.load(r);
  c.rate_limited = counters_.rate_limited.load(r);
  c.receive_errors = counters_.receive_errors.load(r);
  c.stale_events = counters_.stale_events.load(r);
  c.session_open = (session_word_.load(r) & 1) != 0;
  c.session_sender = counters_.session_sender.load(r);
  c.sessions = counters_.sessions.load(r);
  c.session_timeouts = counters_.session_timeouts.load(r);
  c.sender_count = senders_.snapshot(c.senders);
  for (std::size_t i = 0; i < c.rejected.size(); ++i) c.rejected[i] = counters_.rejected[i].load(r);
  return c;
}

int resample_onto_grid(const ReferenceDatagram& d, double sample_time, double* out,
                       int max_columns) noexcept {
  if (max_columns < 1 || d.count < 1) return 0;
  if (d.count == 1 || !(d.dt > 0.0)) {
    std::copy_n(d.sample(0), kSampleValues, out);
    return 1;
  }
  const double span = (d.count - 1) * d.dt;
  const int columns =
      static_cast<int>(std::min<double>(max_columns, std::floor(span / sample_time + 1e-9) + 1.0));
  for (int j = 0; j < columns; ++j) {
    const double s = j * sample_time / d.dt;
    const int i = std::min(static_cast<int>(s), d.count - 2);
    const double a = std::clamp(s - i, 0.0, 1.0);
    const double* lo = d.sample(i);
    const double* hi = d.sample(i + 1);
    for (int v = 0; v < kSampleValues; ++v)
      out[kSampleValues * j + v] = (1.0 - a) * lo[v] + a * hi[v];
  }
  return columns;
}

bool ReferencePlayback::load(const std::filesystem::path& path, double sample_time,
                             const ReferenceBounds& bounds, bool loop, int future_columns,
                             std::string& error) {
  length_ = 0;
  if (!(std::isfinite(sample_time) && sample_time > 0.0) || future_columns < 1) {
    error = path.string() + ": playback needs sample_time > 0 and future_columns >= 1";
    return false;
  }
  formats::ReferenceSignal signal;
  if (!config::read_reference_file(path, bounds, signal, error)) return false;
  const int length = formats::grid_points(signal, sample_time);
  const control::ReferenceHorizon pass =
      formats::resample(signal, signal.t.front(), sample_time, length);
  const Eigen::Index total = loop ? length + future_columns : length;
  samples_.resize(kNy, total);
  for (Eigen::Index k = 0; k < total; ++k) samples_.col(k) = pass.col(k % length);
  length_ = length;
  sample_time_ = sample_time;
  loop_ = loop;
  source_ = path.string();
  return true;
}

ReferenceView ReferencePlayback::at(std::int64_t step) const noexcept {
  ReferenceView view;
  view.source = ReferenceSource::kPlayback;
  if (length_ == 0) return view;
  step = std::max<std::int64_t>(step, 0);
  const std::int64_t s = loop_ ? step % length_ : std::min(step, length_ - 1);
  view.samples = samples_.data() + kSampleValues * s;
  view.columns = static_cast<int>(samples_.cols() - s);
  view.age_s = 0.0;
  view.stale = false;
  view.sequence = static_cast<std::uint64_t>(step);
  view.sender_t0 = static_cast<double>(step) * sample_time_;
  return view;
}

const char* to_string(ShaperPhase phase) {
  switch (phase) {
    case ShaperPhase::kNeutral:
      return "neutral";
    case ShaperPhase::kFadingIn:
      return "fading_in";
    case ShaperPhase::kTracking:
      return "tracking";
    case ShaperPhase::kFadingOut:
      return "fading_out";
  }
  return "unknown";
}

ReferenceShaper::ReferenceShaper(const ReferenceShaperSettings& settings) : settings_(settings) {
  auto& s = settings_;
  if (!(std::isfinite(s.sample_time) && s.sample_time > 0.0)) s.sample_time = 0.05;
  if (!(std::isfinite(s.fade_time) && s.fade_time >= 0.0)) s.fade_time = 0.0;
  s.horizon_columns = std::clamp(s.horizon_columns, 1, kMaxReferenceColumns);
  s.history_columns = std::max(s.history_columns, 1);
  if (!s.neutral.allFinite()) s.neutral = ReferenceShaperSettings{}.neutral;
  // A whole number of cycles, so a fade ends exactly after fade_time (rounded up to T).
  fade_steps_ = std::max(1, static_cast<int>(std::ceil(s.fade_time / s.sample_time - 1e-9)));
  held_.resize(kNy, s.horizon_columns);
  horizon_.resize(kNy, s.horizon_columns);
  history_.resize(kNy, s.history_columns);
  reset();
}

void ReferenceShaper::reset() noexcept {
  held_.colwise() = settings_.neutral;
  horizon_.colwise() = settings_.neutral;
  history_.colwise() = settings_.neutral;
  level_ = 0;
  gain_ = 0.0;
  phase_ = ShaperPhase::kNeutral;
}

void ReferenceShaper::update(const ReferenceView& view, bool track) noexcept {
  const int n = settings_.horizon_columns;
  const bool fresh = view.samples != nullptr && view.columns > 0 && !view.stale;
  if (fresh) {
    for (int k = 0; k < n; ++k) {
      const Eigen::Map<const Vector6> sample(view.samples +
                                             kSampleValues * std::min(k, view.columns - 1));
      if (sample.allFinite()) {
        held_.col(k) = sample;
      } else {
        held_.col(k) = settings_.neutral;
        ++non_finite_replaced_;
      }
    }
  }
  const bool towards_reference = track && fresh;
  level_ = std::clamp(level_ + (towards_reference ? 1 : -1), 0, fade_steps_);
  if (level_ == 0)
    phase_ = ShaperPhase::kNeutral;
  else if (level_ == fade_steps_)
    phase_ = ShaperPhase::kTracking;
  else
    phase_ = towards_reference ? ShaperPhase::kFadingIn : ShaperPhase::kFadingOut;

  const int direction = towards_reference ? 1 : -1;
  for (int k = 0; k < n; ++k) {
    const int level = std::clamp(level_ + direction * k, 0, fade_steps_);
    const double p = static_cast<double>(level) / fade_steps_;
    const double g = 0.5 - 0.5 * std::cos(std::numbers::pi * p);
    horizon_.col(k) = settings_.neutral + g * (held_.col(k) - settings_.neutral);
    if (k == 0) gain_ = g;
  }

  const int h = settings_.history_columns;
  if (h > 1)
    std::memmove(history_.data(), history_.data() + kSampleValues,
                 sizeof(double) * kSampleValues * static_cast<std::size_t>(h - 1));
  history_.col(h - 1) = horizon_.col(0);
}

control::ReferenceKnowledge ReferenceShaper::knowledge() const {
  return control::ReferenceKnowledge(history_.data(), history_.cols(), horizon_.data(),
                                     horizon_.cols());
}

}  // namespace cablecue::daemon
