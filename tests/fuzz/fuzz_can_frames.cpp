// Fuzz target: the CANopen master's receive path (drivers/canopen_master.hpp) and the decoders
// under it (canopen.hpp, cia402.hpp, SocketCAN frames and error frames).
//
// Input: a header choosing the network (drive count, IMU, delay, an emulated drive for the
// first node, and possibly PDO layouts that pass drivers::validate), then operations until the
// input ends: inject a frame (aimed at the ids the master listens to, or anywhere), run a cycle
// (begin_cycle, collect, send_setpoints with any torques), operator requests, clock steps, SDO
// transfers and start-up against whatever answers, bus faults and flushes, the emulated drive's
// measurements and faults, and the raw decoders on a frame of any length. Checked throughout: the
// per-cycle calls never allocate, collect's result and the fault mask are consistent, no torque
// goes to a drive not known to be enabled or beyond the limit, and every decoder round-trips what
// it accepts.
#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include "../support/allocation_counter.hpp"
#include "cablecue/model/winch.hpp"
#include "cablecue/drivers/canopen_master.hpp"
#include "cablecue/emulation/drive_emulator.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"
#include "fuzz_input.hpp"
#include "fuzz_targets.hpp"
#include "linux_can_frame.hpp"

namespace cablecue::fuzz {

namespace {

using namespace cablecue::drivers;

using emulation::DriveEvent;
using emulation::EmulatedDrive;
using emulation::FakeCanBus;
using emulation::FakeCanNetwork;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kCycleNs = 50 * kMs;
constexpr std::size_t kNetworkCapacity = 256;
constexpr std::int64_t kMaxSimulatedNs = 120'000 * kMs;  // bounds the work per input
constexpr int kMaxBlockingCalls = 3;                     // SDO transfers and start-ups per input
// What the emulated drive (cable 0, default winch) measures until the input says otherwise:
// 1000 counts, −10 counts/s, 5000 N.
WinchMeasurements first_measurement() {
  WinchMeasurements m;
  const double count = motor_angle_per_count(WinchParameters{});
  m.motor_angle(0) = 1000.0 * count;
  m.motor_velocity(0) = -10.0 * count;
  m.cable_force(0) = 5000.0;
  return m;
}

constexpr double kScales[] = {1.0, 0.1, 0.001, 1e-9, 10.0, 1000.0, 1e300};

// --- the network ---

std::vector<PdoField> fuzzed_fields(FuzzInput& in) {
  constexpr std::uint8_t kSizes[] = {1, 2, 4};
  std::vector<PdoField> fields(1 + in.u8() % 4);
  for (PdoField& f : fields) {
    const std::uint8_t a = in.u8();
    const std::uint8_t b = in.u8();
    f.signal = static_cast<PdoSignal>(a % kPdoSignalCount);
    f.size_bytes = kSizes[b % 3];
    f.is_signed = (b & 0x10) != 0;
    f.scale = kScales[(b >> 5) % std::size(kScales)];
  }
  return fields;
}

struct NetworkChoice {
  CanSettings settings;
  bool emulated_drive = false;
  std::int64_t delay_ns = 0;
};

NetworkChoice choose_network(FuzzInput& in) {
  NetworkChoice c;
  const std::uint8_t mode = in.u8();
  CanSettings& s = c.settings;
  s.imu.enabled = (mode & 0x01) != 0;
  c.delay_ns = (mode & 0x04) != 0 ? 200'000 : 0;
  c.emulated_drive = (mode & 0x20) != 0;
  switch ((mode >> 3) & 0x03) {
    case 1:
      s.node_ids = {1};
      break;
    case 2:
      s.node_ids.clear();
      for (std::uint8_t id = 1; id <= 16; ++id) s.node_ids.push_back(id);
      break;
    case 3:
      s.node_ids = {3, 126};
      s.master_node_id = 127;
      break;
    default:
      break;
  }
  if ((mode & 0x02) != 0) {
    CanSettings fuzzed = s;
    fuzzed.tpdo1.fields = fuzzed_fields(in);
    fuzzed.tpdo2.fields = fuzzed_fields(in);
    if ((mode & 0x40) != 0) fuzzed.rpdo1.fields = fuzzed_fields(in);
    if (validate(fuzzed).empty()) s = fuzzed;
  }
  if (!validate(s).empty()) s.imu.enabled = false;  // its default ids are those of drive 10
  FUZZ_CHECK(validate(s).empty());
  return c;
}

bool layout_is_finite(const PdoLayout& layout) {
  for (const PdoField& f : layout.fields)
    if (f.signal != PdoSignal::kPadding && !std::isfinite(f.scale * 4294967295.0)) return false;
  return true;
}

class Rig {
 public:
  explicit Rig(const NetworkChoice& choice)
      : settings_(choice.settings),
        master_bus_(net_.add_endpoint()),
        injector_(net_.add_endpoint()),
        master_(master_bus_, settings_) {
    net_.set_delay_ns(choice.delay_ns);
    finite_feedback_ = layout_is_finite(settings_.tpdo1) && layout_is_finite(settings_.tpdo2);
    // What the master sends: RPDOs within the torque limit.
    injector_.set_handler([this](const CanFrame& f) { check_sent(f); });
    if (choice.emulated_drive) {
      FakeCanBus& bus = net_.add_endpoint();
      drive_ = std::make_unique<EmulatedDrive>(bus, settings_, settings_.node_ids[0],
                                               WinchParameters{});
      bus.set_handler([this](const CanFrame& f) {
        if (drive_->handle(f, net_.now_ns()) == DriveEvent::kSync) drive_->send_tpdos(measured_, 0);
      });
      net_.add_ticker([this](std::int64_t t) { drive_->update(t); });
      drive_->power_on(0);
    }
  }

  void run(FuzzInput& in) {
    while (!in.empty() && net_.now_ns() < kMaxSimulatedNs) {
      const std::uint8_t op = in.u8();
      switch (op % 16) {
        case 0:
        case 1:
        case 2:
        case 3:
        case 4:
        case 5:
          inject(in);
          break;
        case 6:
        case 7:
          cycle(in, true);
          break;
        case 8:
          cycle(in, false);
          break;
        case 9:
          request(in.u8());
          break;
        case 10:
          net_.advance_to(net_.now_ns() + (in.u8() + 1) * kMs);
          break;
        case 11:
          sdo(in);
          break;
        case 12:
          start_up();
          break;
        case 13:
          bus_fault(in.u8());
          break;
        case 14:
          measure(in);
          break;
        default:
          decoders(in);
          break;
      }
      check_master();
    }
  }

 private:
  std::uint32_t target_id(FuzzInput& in) {
    const std::uint8_t kind = in.u8();
    const std::uint8_t which = in.u8();
    const std::size_t n = settings_.node_ids.size();
    const std::uint8_t node = which % (n + 1) < n ? settings_.node_ids[which % (n + 1)]
                                                  : static_cast<std::uint8_t>(which);
    switch (kind % 8) {
      case 0:
        return settings_.tpdo1.cob_id(node);
      case 1:
        return settings_.tpdo2.cob_id(node);
      case 2:
        return settings_.emcy_cob_id_base + node;
      case 3:
        return settings_.heartbeat_cob_id_base + node;
      case 4:
        return settings_.sdo_response_cob_id_base + node;
      case 5:
        return (which & 1) ? settings_.imu.gyro.cob_id(0) : settings_.imu.accel.cob_id(0);
      case 6:
        return settings_.rpdo1.cob_id(node);  // heard by the emulated drive
      default:
        return in.u16() & 0x7FF;
    }
  }

  void inject(FuzzInput& in) {
    CanFrame f;
    f.id = target_id(in);
    const std::uint8_t len = in.u8();
    f.len = static_cast<std::uint8_t>(len & 0x0F);  // > 8 is refused by the bus
    if ((len & 0x30) == 0x30) {
      f.flags = static_cast<std::uint8_t>((len >> 6) & 0x03);
      if (f.flags & CanFrame::kExtended) f.id |= static_cast<std::uint32_t>(in.u16()) << 11;
    }
    const auto payload = in.bytes(std::min<std::size_t>(f.len, 8));
    std::copy(payload.begin(), payload.end(), f.data.begin());
    const SendResult r = injector_.send(f);
    FUZZ_CHECK((r == SendResult::kInvalidFrame) == (f.len > 8));
  }

  void cycle(FuzzInput& in, bool full) {
    const std::uint8_t pattern = in.u8();
    const std::size_t n = master_.drives();
    std::size_t count = n;
    if ((pattern & 0xC0) == 0xC0) count = (pattern & 0x20) ? n - 1 : n + 1;  // refused whole
    for (std::size_t i = 0; i < count; ++i) {
      switch (pattern & 0x03) {
        case 0:
          torques_[i] = 0.0;
          break;
        case 1:
          torques_[i] = in.f64();
          break;
        case 2:
          torques_[i] = static_cast<std::int16_t>(in.u16());
          break;
        default:
          torques_[i] = kScales[in.u8() % std::size(kScales)] * ((i & 1) ? -1.0 : 1.0);
          break;
      }
    }
    const std::int64_t t0 = net_.now_ns();
    CollectResult result;
    {
      cablecue::testing::AllocationCounter allocations;
      master_.begin_cycle();
      result = master_.collect(t0 + static_cast<std::int64_t>(settings_.tpdo_window_us) * 1000);
      master_.send_setpoints(std::span<const double>(torques_.data(), count));
      FUZZ_CHECK(allocations.count() == 0);
    }
    check_collect(result);
    check_setpoints();
    if (full) net_.advance_to(std::max(net_.now_ns(), t0 + kCycleNs));
  }

  void request(std::uint8_t which) {
    cablecue::testing::AllocationCounter allocations;
    switch (which % 4) {
      case 0:
        master_.request_enable();
        break;
      case 1:
        master_.request_disable();
        break;
      case 2:
        master_.request_quick_stop();
        break;
      default:
        master_.request_fault_reset();
        break;
    }
    FUZZ_CHECK(allocations.count() == 0);
  }

  // What the emulated drive measures next, and a drive fault.
  void measure(FuzzInput& in) {
    const std::uint32_t position = in.u32();
    measured_.motor_angle(0) =
        static_cast<std::int32_t>(position) * motor_angle_per_count(WinchParameters{});
    measured_.cable_force(0) = 0.1 * static_cast<std::int32_t>(in.u32());
    if (drive_ && (position & 1) != 0) drive_->inject_fault(in.u16(), net_.now_ns());
  }

  // Blocking set-up calls: answered by the emulated drive or by frames injected with a delay.
  void sdo(FuzzInput& in) {
    const std::uint8_t node = in.u8() % 2 ? settings_.node_ids[0] : in.u8();
    const std::uint16_t index = in.u16();
    const std::uint8_t sub = in.u8();
    const std::uint32_t value = in.u32();
    if (++blocking_calls_ > kMaxBlockingCalls) return;
    std::uint32_t abort = 0;
    SdoStatus s;
    if (value & 1) {
      std::uint32_t read = 0;
      s = master_.sdo_read(node, index, sub, read, &abort);
    } else {
      s = master_.sdo_write(node, index, sub, value, static_cast<std::uint8_t>(value >> 29),
                            &abort);
    }
    FUZZ_CHECK(s <= SdoStatus::kUnexpected);
    FUZZ_CHECK(std::string_view(to_string(s)) != "?");
  }

  void start_up() {
    if (++blocking_calls_ > kMaxBlockingCalls) return;
    const StartUpResult r = master_.start_up();
    FUZZ_CHECK(std::string_view(to_string(r.status)) != "?");
    if (r.status == StartUpStatus::kOk)
      for (std::size_t i = 0; i < master_.drives(); ++i)
        FUZZ_CHECK(master_.node(i).nmt == canopen::NmtState::kOperational);
  }

  void bus_fault(std::uint8_t which) {
    switch (which % 5) {
      case 0:
        master_bus_.go_bus_off();
        break;
      case 1:
        master_bus_.restart();
        break;
      case 2:
        master_bus_.fail_next_sends(which >> 2);
        break;
      case 3:
        net_.set_loss_probability((which >> 3) / 31.0, which);
        break;
      default: {
        cablecue::testing::AllocationCounter allocations;
        master_.flush_pending();  // stale setpoints on stop
        FUZZ_CHECK(allocations.count() == 0);
        break;
      }
    }
  }

  // The decoders on a frame of any length, and the SocketCAN conversion.
  void decoders(FuzzInput& in) {
    CanFrame f;
    f.id = in.u16() & 0x7FF;
    f.len = in.u8();
    const auto payload = in.bytes(8);
    std::copy(payload.begin(), payload.end(), f.data.begin());

    canopen::SdoMessage sdo;
    FUZZ_CHECK(canopen::decode_sdo(f, sdo) == (f.len == 8));
    if (f.len == 8) {
      FUZZ_CHECK(sdo.size <= 4);
      canopen::SdoMessage again;
      FUZZ_CHECK(canopen::decode_sdo(canopen::make_sdo(f.id, sdo), again));
      FUZZ_CHECK(again.command == sdo.command && again.index == sdo.index &&
                 again.subindex == sdo.subindex && again.size == sdo.size &&
                 again.value == sdo.value);
    }
    canopen::EmcyMessage emcy;
    FUZZ_CHECK(canopen::decode_emcy(f, emcy) == (f.len == 8));
    if (f.len == 8) FUZZ_CHECK(canopen::make_emcy(0, 0, emcy).data == f.data);

    for (const PdoLayout* layout : {&settings_.tpdo1, &settings_.tpdo2, &settings_.rpdo1,
                                    &settings_.imu.accel, &settings_.imu.gyro})
      check_pdo_round_trip(*layout, f);

    const std::uint16_t sw = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
    const cia402::State state = cia402::decode_statusword(sw);
    if (state != cia402::State::kUnknown)
      FUZZ_CHECK(cia402::decode_statusword(cia402::encode_statusword(state)) == state);
    FUZZ_CHECK(std::string_view(cia402::to_string(state)) != "?");
    const std::uint16_t previous = static_cast<std::uint16_t>(f.data[2] | (f.data[3] << 8));
    for (const cia402::Target target :
         {cia402::Target::kEnabled, cia402::Target::kDisabled, cia402::Target::kQuickStop}) {
      const std::uint16_t cw =
          cia402::next_controlword(state, target, (f.data[4] & 1) != 0, previous);
      const cia402::State next = cia402::apply_controlword(state, cw, previous);
      // The master never powers a drive up that it does not want enabled.
      if (target != cia402::Target::kEnabled) FUZZ_CHECK(next != cia402::State::kOperationEnabled);
    }

    BusStatistics stats;
    BusState bus_state = BusState::kActive;
    const std::uint32_t error_class =
        f.id | (std::uint32_t{f.len} << 11) | (std::uint32_t{sw} << 16);
    account_error(stats, bus_state, decode_error_frame(error_class, f.data));
    FUZZ_CHECK(std::string_view(to_string(bus_state)) != "?");

    can_frame raw{};
    std::memcpy(&raw, payload.data(), std::min(payload.size(), sizeof raw));
    raw.can_id = in.u32();
    raw.len = f.len;
    const CanFrame converted = detail::from_linux(raw);
    FUZZ_CHECK(converted.len <= 8);
    can_frame back{};
    FUZZ_CHECK(detail::to_linux(converted, back));
    FUZZ_CHECK(back.len == converted.len);
    FUZZ_CHECK(std::memcmp(back.data, raw.data, 8) == 0);
  }

  static void check_pdo_round_trip(const PdoLayout& layout, const CanFrame& f) {
    canopen::PdoValues values{};
    const bool ok = canopen::decode_pdo(layout, f, values);
    FUZZ_CHECK(ok == (f.len == layout.payload_bytes() && f.len <= 8));
    if (!ok) return;
    for (const double v : values)
      if (!std::isfinite(v)) return;  // a huge scale overflows: not encodable
    CanFrame again;
    canopen::encode_pdo(layout, 0, values, again);
    FUZZ_CHECK(again.len == f.len);
    std::size_t at = 0;
    for (const PdoField& field : layout.fields) {
      if (field.signal != PdoSignal::kPadding)
        for (std::size_t i = at; i < at + field.size_bytes; ++i)
          FUZZ_CHECK(again.data[i] == f.data[i]);
      at += field.size_bytes;
    }
  }

  // --- checks ---

  void check_sent(const CanFrame& f) {
    for (const std::uint8_t id : settings_.node_ids) {
      if (f.id != settings_.rpdo1.cob_id(id)) continue;
      canopen::PdoValues v{};
      FUZZ_CHECK(canopen::decode_pdo(settings_.rpdo1, f, v));
      const double torque = canopen::value(v, PdoSignal::kTargetTorque);
      FUZZ_CHECK(std::isfinite(torque));
      // The field's resolution rounds the limit.
      double resolution = 0.0;
      for (const PdoField& field : settings_.rpdo1.fields)
        if (field.signal == PdoSignal::kTargetTorque) resolution = field.scale;
      FUZZ_CHECK(std::abs(torque) <= settings_.torque_limit_permille + resolution);
    }
  }

  void check_collect(const CollectResult& r) {
    const std::uint32_t all = all_drives();
    FUZZ_CHECK(r.received <= r.expected);
    FUZZ_CHECK(r.complete == (r.received == r.expected));
    FUZZ_CHECK((r.missing_tpdo1 & ~all) == 0 && (r.missing_tpdo2 & ~all) == 0);
    if (r.complete) FUZZ_CHECK(r.missing_tpdo1 == 0 && r.missing_tpdo2 == 0);
    for (std::size_t i = 0; i < master_.drives(); ++i) {
      const DriveFeedback& fb = master_.feedback(i);
      FUZZ_CHECK(fb.tpdo1_fresh == ((r.missing_tpdo1 >> i & 1u) == 0));
      FUZZ_CHECK(fb.tpdo2_fresh == ((r.missing_tpdo2 >> i & 1u) == 0));
      if (fb.tpdo1_fresh || fb.tpdo2_fresh) FUZZ_CHECK(r.last_tpdo_time_ns >= r.sync_time_ns);
    }
  }

  void check_setpoints() {
    for (std::size_t i = 0; i < master_.drives(); ++i) {
      const NodeStatus& node = master_.node(i);
      FUZZ_CHECK(std::abs(node.last_target_torque) <= settings_.torque_limit_permille + 0.5);
      // Torque only in the RPDO that enables operation: from operation enabled, or from
      // switched on (that RPDO holds the winch while the brake opens).
      const cia402::State state = master_.feedback(i).state;
      if (node.last_target_torque != 0)
        FUZZ_CHECK(node.target == cia402::Target::kEnabled &&
                   node.last_controlword == cia402::controlword::kEnableOperation &&
                   (state == cia402::State::kOperationEnabled ||
                    state == cia402::State::kSwitchedOn));
    }
  }

  void check_master() {
    FUZZ_CHECK((master_.fault_mask() & ~all_drives()) == 0);
    for (std::size_t i = 0; i < master_.drives(); ++i) {
      const DriveFeedback& fb = master_.feedback(i);
      FUZZ_CHECK((fb.state == cia402::State::kUnknown && fb.statusword == 0) ||
                 fb.state == cia402::decode_statusword(fb.statusword));
      if (finite_feedback_)
        FUZZ_CHECK(std::isfinite(fb.position_counts) && std::isfinite(fb.velocity_counts_s) &&
                   std::isfinite(fb.torque_actual_permille) && std::isfinite(fb.cable_force_N));
    }
    const ImuFeedback& imu = master_.imu();
    if (imu.in_range)
      for (std::size_t k = 0; k < 3; ++k)
        FUZZ_CHECK(std::abs(imu.specific_force[k]) <= settings_.imu.accel_range &&
                   std::abs(imu.angular_velocity[k]) <= settings_.imu.gyro_range);
  }

  std::uint32_t all_drives() const {
    return static_cast<std::uint32_t>((std::uint64_t{1} << master_.drives()) - 1);
  }

  CanSettings settings_;
  FakeCanNetwork net_{kNetworkCapacity};
  FakeCanBus& master_bus_;
  FakeCanBus& injector_;
  CanopenMaster master_;
  std::unique_ptr<EmulatedDrive> drive_;
  WinchMeasurements measured_ = first_measurement();
  std::array<double, 17> torques_{};
  bool finite_feedback_ = true;
  int blocking_calls_ = 0;
};

}  // namespace

int fuzz_can_frames(const std::uint8_t* data, std::size_t size) {
  FuzzInput in(data, size);
  const NetworkChoice choice = choose_network(in);
  Rig rig(choice);
  rig.run(in);
  return 0;
}

}  // namespace cablecue::fuzz
