#pragma once
/// @file
/// Reference input of the daemon (docs/architecture.md and docs/interfaces.md): where the cycle
/// thread gets the (f, ω) reference it tracks.
///
/// - `ReferenceInput`: a UDP socket (loopback by default) read on its own thread; datagrams from
///   senders on the allow-list, within their own sender's rate limit, from the run's session
///   sender while a run is on, that pass `parse_reference_datagram` and the per-sender sequence
///   check are resampled onto the controller grid T and published through a wait-free triple
///   buffer. The cycle thread calls `run_session(running)` and `latest(now)`: never blocks, never
///   allocates, and gets the newest reference of the run's sender with its age and a stale flag.
///
///   **The run's session**: when a run starts (`run_session(true)`), the first sender of a valid
///   datagram — or the configured `session_sender` — owns the reference until the run ends or
///   that sender has been silent for `session_timeout`; datagrams of every other sender are
///   rejected (`foreign_sender`), and nothing received before the run started is tracked.
/// - `ReferencePlayback`: a reference CSV file played back by the daemon itself; it knows the
///   true future, so the `oracle` predictor can be used.
/// - `ReferenceShaper` (cycle thread, pure computation): turns a `ReferenceView` into the
///   reference the controller tracks, fading in when running starts and out to neutral
///   (the machine's rest output: f = g, ω = 0) on stop or stale input, with a raised cosine. Its
///   output is always finite.
///
/// Threads: `ReferenceInput::start/stop` and `ReferencePlayback::load` at set-up;
/// `ReferenceInput::latest`, `ReferencePlayback::at` and `ReferenceShaper::update` on the cycle
/// thread (allocation-free, noexcept); `counters()` from any thread.

#include <array>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "cablecue/config/reference_settings.hpp"
#include "cablecue/control/reference_prediction.hpp"
#include "cablecue/daemon/reference_datagram.hpp"
#include "cablecue/daemon/reference_senders.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue::daemon {

using config::kDefaultReferencePort;
using config::kMaxReferenceColumns;
using config::ReferenceSettings;
using config::ReferenceSourceKind;

/// Single-writer single-reader triple buffer: the writer fills `write_buffer()` and calls
/// `publish()`; the reader calls `update()` and reads `read_buffer()`, which stays untouched
/// by the writer until the reader's next `update()`. Both sides are wait-free.
template <class T>
class TripleBuffer {
 public:
  T& write_buffer() noexcept { return buffers_[back_]; }
  void publish() noexcept {
    back_ = static_cast<std::uint8_t>(middle_.exchange(back_ | kFresh, std::memory_order_acq_rel) &
                                      kIndex);
  }
  /// Takes the newest published buffer if there is one; true when it changed.
  bool update() noexcept {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    front_ =
        static_cast<std::uint8_t>(middle_.exchange(front_, std::memory_order_acq_rel) & kIndex);
    return true;
  }
  const T& read_buffer() const noexcept { return buffers_[front_]; }

 private:
  static constexpr std::uint8_t kIndex = 0x3;
  static constexpr std::uint8_t kFresh = 0x4;
  std::array<T, 3> buffers_{};
  alignas(64) std::atomic<std::uint8_t> middle_{1};
  alignas(64) std::uint8_t back_ = 0;   // writer only
  alignas(64) std::uint8_t front_ = 2;  // reader only
};

/// Where a reference came from.
enum class ReferenceSource : std::int32_t { kNone = 0, kUdp = 1, kPlayback = 2 };

/// A reference as the cycle thread sees it: samples on the controller grid, column 0 the
/// reference for the current control instant. Points into storage of the source, valid until
/// the next call on that source.
struct ReferenceView {
  const double* samples = nullptr;  ///< 6 × columns, column-major (f m/s², ω rad/s)
  int columns = 0;                  ///< 0: nothing received yet
  double age_s = std::numeric_limits<double>::infinity();  ///< since reception
  bool stale = true;           ///< no reference, or older than the timeout
  std::uint64_t sequence = 0;  ///< datagram sequence (UDP) or step (playback)
  double sender_t0 = 0.0;      ///< t0 of the datagram, or playback time, s
  ReferenceSource source = ReferenceSource::kNone;
};

/// One published reference (UDP), resampled onto the grid T at reception.
struct ReferenceFrame {
  std::int64_t received_ns = 0;
  std::uint64_t session = 0;  ///< the session word it was received in (ReferenceInput)
  std::uint64_t sequence = 0;
  double sender_t0 = 0.0;
  int columns = 0;
  std::array<double, kSampleValues * kMaxReferenceColumns> samples{};
};

/// Settings of the UDP reference input (config: `daemon.reference`).
using config::ReferenceInputSettings;
/// validate(ReferenceInputSettings), validate(ReferenceShaperSettings).
using config::validate;

/// Counts of what the reference input did (a consistent-enough snapshot of relaxed atomics).
struct ReferenceInputCounters {
  std::uint64_t received = 0;        ///< datagrams read from the socket
  std::uint64_t accepted = 0;        ///< published
  std::uint64_t refused_sender = 0;  ///< not on the allow-list
  std::uint64_t rate_limited = 0;    ///< dropped above the rate limit
  std::uint64_t receive_errors = 0;  ///< recvfrom failures other than EAGAIN/EINTR
  std::uint64_t stale_events = 0;    ///< fresh → stale transitions seen by latest()
  /// Rejections by DatagramStatus (index 0, kAccepted, stays 0).
  std::array<std::uint64_t, kDatagramStatusCount> rejected{};
  bool session_open = false;           ///< a run is on
  SenderKey session_sender = 0;        ///< who owns the run's reference (0: nobody yet)
  std::uint64_t sessions = 0;          ///< runs' sessions a sender took
  std::uint64_t session_timeouts = 0;  ///< sessions ended by their sender's silence
  /// The senders heard (the first `sender_count` entries).
  std::array<SenderCounts, ReferenceSenders::kMaxSenders> senders{};
  int sender_count = 0;

  std::uint64_t rejected_total() const;
  std::uint64_t rejected_by(DatagramStatus status) const {
    return rejected[static_cast<std::size_t>(status)];
  }
};

/// For the daemon's status reply: {"received":…, "rejected":{"too_short":…, …}, …}.
void to_json(nlohmann::json& j, const ReferenceInputCounters& c);

/// The UDP reference input. Not copyable; create at set-up (it holds ~150 kB of buffers).
class ReferenceInput {
 public:
  explicit ReferenceInput(ReferenceInputSettings settings);
  ~ReferenceInput();
  ReferenceInput(const ReferenceInput&) = delete;
  ReferenceInput& operator=(const ReferenceInput&) = delete;

  /// Validates the settings, binds the socket and starts the receiver thread. False with
  /// `error` set on failure (nothing left running).
  bool start(std::string& error);
  /// Stops and joins the receiver thread and closes the socket. Idempotent.
  void stop();
  bool running() const { return thread_.joinable(); }

  /// Port actually bound (useful with port 0); 0 before start().
  std::uint16_t port() const { return bound_port_; }
  const ReferenceInputSettings& settings() const { return settings_; }

  /// Cycle thread only, before latest(): whether a run is on (the daemon tracks its reference).
  /// A rising edge opens a new session, a falling one closes it. Wait-free.
  void run_session(bool running) noexcept;

  /// Cycle thread only: the newest accepted reference as of `now_ns` (CLOCK_MONOTONIC) — while
  /// a session is open, the newest of that session's sender only. For a
  /// horizon older than T the view starts at the column of the current control instant
  /// (floor(age / T), the last column held). Wait-free, allocation-free.
  ReferenceView latest(std::int64_t now_ns) noexcept;

  /// Any thread.
  ReferenceInputCounters counters() const noexcept;

 private:
  struct Counters {
    std::atomic<std::uint64_t> received{0}, accepted{0}, refused_sender{0}, rate_limited{0},
        receive_errors{0}, stale_events{0}, sessions{0}, session_timeouts{0};
    std::atomic<SenderKey> session_sender{0};
    std::array<std::atomic<std::uint64_t>, kDatagramStatusCount> rejected{};
  };
  struct AllowedNetwork {
    std::uint32_t address;  // host byte order
    std::uint32_t mask;
  };

  void receive_loop();
  void handle_datagram(std::size_t size, std::uint32_t address, std::uint16_t port,
                       std::int64_t now_ns);
  bool sender_allowed(std::uint32_t address) const;
  /// Follows the cycle's session word; ends a session whose sender fell silent.
  void follow_session(std::int64_t now_ns) noexcept;

  ReferenceInputSettings settings_;
  std::vector<AllowedNetwork> allowed_;
  int socket_fd_ = -1;
  int wake_fd_ = -1;
  std::uint16_t bound_port_ = 0;
  std::thread thread_;

  // Receiver thread only.
  std::unique_ptr<std::byte[]> receive_buffer_;
  std::unique_ptr<ReferenceDatagram> datagram_;
  SequenceTracker sequences_;      // per (address, port); authentication off
  SequenceTracker key_sequences_;  // per key id (as address, port 0); authentication on
  ReferenceSenders senders_;
  SenderKey fixed_owner_ = 0;       // session_sender, 0: the first valid sender
  std::uint64_t seen_session_ = 0;  // the session word last acted on
  SenderKey owner_ = 0;             // the session's sender, 0: none yet (or no session)
  int owner_entry_ = -1;
  std::int64_t owner_heard_ns_ = 0;

  /// (epoch << 1) | open, written by the cycle thread, read by the receiver.
  std::atomic<std::uint64_t> session_word_{0};

  std::unique_ptr<TripleBuffer<ReferenceFrame>> frames_;
  // Cycle thread only.
  bool was_fresh_ = false;
  bool session_open_ = false;
  std::uint64_t session_epoch_ = 0;

  Counters counters_;
};

/// Resamples datagram samples (spacing dt) onto the grid T by linear interpolation, column 0 at
/// the first sample, as many columns as the datagram spans (at most `max_columns`). Returns the
/// number of columns written into `out` (6 per column).
int resample_onto_grid(const ReferenceDatagram& datagram, double sample_time, double* out,
                       int max_columns) noexcept;

/// A reference CSV file played back by the daemon (docs/interfaces.md reference file), resampled
/// onto the grid T at load. Step k is the control instant k·T after playback started.
class ReferencePlayback {
 public:
  /// Reads `path` (a reference CSV), checks it against `bounds`, resamples onto T.
  /// With `loop`, step k plays sample k mod length and views stay `future_columns` long across
  /// the wrap. False with `error` ("FILE:LINE: ...") on failure.
  bool load(const std::filesystem::path& path, double sample_time, const ReferenceBounds& bounds,
            bool loop, int future_columns, std::string& error);

  bool loaded() const { return length_ > 0; }
  /// Samples of one pass on the grid.
  std::int64_t length() const { return length_; }
  bool loops() const { return loop_; }
  /// Whether step k is past the end (never when looping).
  bool finished(std::int64_t step) const noexcept { return !loop_ && step >= length_; }
  const std::string& source() const { return source_; }

  /// The reference at step k ≥ 0 with the true future after it: the rest of the file (the last
  /// sample held once past the end) or, looping, at least `future_columns` columns. Age 0,
  /// never stale once loaded. Allocation-free.
  ReferenceView at(std::int64_t step) const noexcept;

 private:
  control::ReferenceHorizon samples_;  // 6 × (length + wrap columns)
  std::int64_t length_ = 0;
  double sample_time_ = 0.05;
  bool loop_ = false;
  std::string source_;
};

/// Settings of the reference shaper (config: `daemon.reference`).
using config::ReferenceShaperSettings;

enum class ShaperPhase : std::uint8_t { kNeutral, kFadingIn, kTracking, kFadingOut };
const char* to_string(ShaperPhase phase);

/// Fades between neutral and the source's reference (cycle thread). Gain g ∈ [0, 1] follows a
/// raised cosine g = (1 − cos πp)/2 of a progress p = level / M, M = ceil(fade_time / T), whose
/// level moves by one per cycle towards M while tracking a fresh reference and towards 0
/// otherwise, so reversals mid-fade stay continuous and a full fade takes exactly M cycles.
/// Column k of the output is neutral + g((level ± k)/M)·(ref_k − neutral): the planned
/// continuation of the fade, so the controller previews it. A stale or missing
/// reference is replaced by the last fresh one (or neutral) while it fades out.
class ReferenceShaper {
 public:
  /// Allocates its storage; `settings` must be valid (see validate()); invalid values are
  /// clamped to the nearest valid ones.
  explicit ReferenceShaper(const ReferenceShaperSettings& settings);

  /// One control instant: `track` is true while the daemon is running (tracking). Allocation-
  /// free, noexcept.
  void update(const ReferenceView& view, bool track) noexcept;
  /// Back to neutral at once, history cleared.
  void reset() noexcept;

  /// ŷ_0 … ŷ_N (6 × horizon_columns).
  const control::ReferenceHorizon& horizon() const { return horizon_; }
  /// ŷ_0, the reference of the current control instant.
  Output current() const { return horizon_.col(0); }
  /// History (oldest first, the last column = ŷ_0) and the future (= horizon()).
  control::ReferenceKnowledge knowledge() const;

  double gain() const { return gain_; }
  ShaperPhase phase() const { return phase_; }
  /// True when the output is exactly neutral (faded out).
  bool at_neutral() const { return level_ == 0; }
  /// Non-finite input values replaced by neutral (should stay 0: sources validate).
  std::uint64_t non_finite_replaced() const { return non_finite_replaced_; }
  const ReferenceShaperSettings& settings() const { return settings_; }

 private:
  ReferenceShaperSettings settings_;
  int fade_steps_ = 1;  // cycles of a full fade
  int level_ = 0;       // 0 (neutral) … fade_steps_ (tracking)
  double gain_ = 0.0;
  ShaperPhase phase_ = ShaperPhase::kNeutral;
  control::ReferenceHorizon held_;     // last fresh reference, horizon_columns
  control::ReferenceHorizon horizon_;  // output
  control::ReferenceHorizon history_;  // history_columns, neutral before the first update
  std::uint64_t non_finite_replaced_ = 0;
};

}  // namespace cablecue::daemon
