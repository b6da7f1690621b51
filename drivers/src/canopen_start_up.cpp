// The master's start-up: NMT reset, boot-up, identity, PDO configuration by CiA 301 with
// read-back, heartbeats and mode, then NMT start. A failure names node, object and cause.
#include "cablecue/drivers/canopen_master.hpp"

#include <cstdio>

namespace cablecue::drivers {

using canopen::NmtCommand;
using canopen::NmtState;

namespace {
constexpr std::int64_t kMs = 1'000'000;
constexpr std::uint16_t kTpdoCommunicationBase = canopen::od::kTpdoCommunication;
constexpr const char* kIdentityNames[] = {"vendor id", "product code", "revision", "serial number"};
}  // namespace

const char* to_string(StartUpStatus status) {
  switch (status) {
    case StartUpStatus::kOk:
      return "ok";
    case StartUpStatus::kBootTimeout:
      return "no boot-up";
    case StartUpStatus::kSdoFailed:
      return "SDO failed";
    case StartUpStatus::kModeMismatch:
      return "mode of operation not accepted";
    case StartUpStatus::kNotOperational:
      return "not operational";
    case StartUpStatus::kIdentityMismatch:
      return "identity mismatch";
    case StartUpStatus::kVerifyFailed:
      return "read-back mismatch";
  }
  return "?";
}

std::string describe(const StartUpResult& r) {
  if (r.status == StartUpStatus::kOk) return "ok";
  char object[16];
  std::snprintf(object, sizeof object, "0x%04X:%02X", static_cast<unsigned>(r.index),
                static_cast<unsigned>(r.subindex));
  char buf[256];
  switch (r.status) {
    case StartUpStatus::kSdoFailed:
      if (r.sdo == SdoStatus::kAborted)
        std::snprintf(buf, sizeof buf, "node %u: SDO %s %s aborted 0x%08X (%s)",
                      static_cast<unsigned>(r.node_id), r.write ? "write" : "read", object,
                      static_cast<unsigned>(r.abort_code), canopen::sdo_abort_text(r.abort_code));
      else
        std::snprintf(buf, sizeof buf, "node %u: SDO %s %s failed: %s",
                      static_cast<unsigned>(r.node_id), r.write ? "write" : "read", object,
                      to_string(r.sdo));
      break;
    case StartUpStatus::kIdentityMismatch:
      std::snprintf(buf, sizeof buf, "node %u: identity %s (%s) expected 0x%08X, got 0x%08X",
                    static_cast<unsigned>(r.node_id), object,
                    r.subindex >= 1 && r.subindex <= 4 ? kIdentityNames[r.subindex - 1] : "?",
                    static_cast<unsigned>(r.expected), static_cast<unsigned>(r.got));
      break;
    case StartUpStatus::kVerifyFailed:
      std::snprintf(buf, sizeof buf, "node %u: %s read back 0x%08X, written 0x%08X",
                    static_cast<unsigned>(r.node_id), object, static_cast<unsigned>(r.got),
                    static_cast<unsigned>(r.expected));
      break;
    case StartUpStatus::kModeMismatch:
      std::snprintf(buf, sizeof buf, "node %u: %s mode of operation expected %d, got %d",
                    static_cast<unsigned>(r.node_id), object,
                    static_cast<int>(static_cast<std::int8_t>(r.expected & 0xFF)),
                    static_cast<int>(static_cast<std::int8_t>(r.got & 0xFF)));
      break;
    default:
      std::snprintf(buf, sizeof buf, "node %u: %s", static_cast<unsigned>(r.node_id),
                    to_string(r.status));
      break;
  }
  return buf;
}

void CanopenMaster::send_nmt(NmtCommand command, std::uint8_t node) {
  (void)bus_.send(canopen::make_nmt(settings_.nmt_cob_id, command, node));
}

bool CanopenMaster::all_booted() const {
  // State was cleared and stale frames dropped at the reset: any heartbeat since proves life
  // (the boot-up message itself may have been lost).
  for (const auto& n : nodes_)
    if (!n.boot_up_seen && n.last_heartbeat_ns == 0) return false;
  return true;
}

bool CanopenMaster::all_operational() const {
  for (const auto& n : nodes_)
    if (n.nmt != NmtState::kOperational) return false;
  return true;
}

bool CanopenMaster::wait_for(std::int64_t deadline_ns, bool (CanopenMaster::*done)() const) {
  while (!(this->*done)()) {
    if (bus_.now_ns() >= deadline_ns) return false;
    drain(deadline_ns, false);
  }
  return true;
}

bool CanopenMaster::configure_drive(NodeStatus& n, StartUpResult& result) {
  const std::uint8_t id = n.node_id;
  const auto sdo_failed = [&](std::uint16_t index, std::uint8_t sub, bool write, SdoStatus s,
                              std::uint32_t abort) {
    result.status = StartUpStatus::kSdoFailed;
    result.node_id = id;
    result.index = index;
    result.subindex = sub;
    result.write = write;
    result.sdo = s;
    result.abort_code = s == SdoStatus::kAborted ? abort : 0;
    return false;
  };
  const auto mismatch = [&](StartUpStatus status, std::uint16_t index, std::uint8_t sub,
                            std::uint32_t expected, std::uint32_t got) {
    result.status = status;
    result.node_id = id;
    result.index = index;
    result.subindex = sub;
    result.expected = expected;
    result.got = got;
    return false;
  };
  const auto mask_of = [](std::uint8_t size) {
    return size >= 4 ? 0xFFFFFFFFu : (1u << (8 * size)) - 1u;
  };
  const auto read = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t& value) {
    std::uint32_t abort = 0;
    const SdoStatus s = sdo_read(id, index, sub, value, &abort);
    return s == SdoStatus::kOk || sdo_failed(index, sub, false, s, abort);
  };
  const auto write = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                         std::uint8_t size) {
    std::uint32_t abort = 0;
    const SdoStatus s = sdo_write(id, index, sub, value & mask_of(size), size, &abort);
    return s == SdoStatus::kOk || sdo_failed(index, sub, true, s, abort);
  };
  const auto verify = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t expected,
                          std::uint8_t size) {
    std::uint32_t got = 0;
    if (!read(index, sub, got)) return false;
    const std::uint32_t m = mask_of(size);
    return (got & m) == (expected & m) ||
           mismatch(StartUpStatus::kVerifyFailed, index, sub, expected & m, got & m);
  };

  // Identity first: a wrong drive is not configured at all.
  const std::optional<std::uint32_t>* expected_identity[] = {&settings_.identity.vendor_id,
                                                             &settings_.identity.product_code,
                                                             &settings_.identity.revision, nullptr};
  for (std::uint8_t sub = 1; sub <= 4; ++sub) {
    std::uint32_t& v = n.identity[sub - 1];
    if (!read(canopen::od::kIdentity, sub, v)) return false;
    const auto* e = expected_identity[sub - 1];
    if (e && e->has_value() && **e != v)
      return mismatch(StartUpStatus::kIdentityMismatch, canopen::od::kIdentity, sub, **e, v);
  }

  // The device name (optional in CiA 301): kept for diagnostics, never a reason to fail.
  {
    std::string name;
    std::uint32_t abort = 0;
    device_names_[static_cast<std::size_t>(&n - nodes_.data())] =
        sdo_read_string(id, canopen::od::kDeviceName, 0, name, &abort) == SdoStatus::kOk ? name
                                                                                         : "";
  }

  // PDOs by the CiA 301 procedure.
  const auto configure_pdo = [&](std::uint16_t comm, std::uint16_t map, const PdoLayout* layout,
                                 std::uint8_t type) {
    std::uint32_t cob = 0;
    if (layout == nullptr) {  // unused: disabled where the drive has it
      std::uint32_t abort = 0;
      const SdoStatus s = sdo_read(id, comm, 1, cob, &abort);
      if (s == SdoStatus::kAborted &&
          (abort == canopen::sdo_abort::kNoObject || abort == canopen::sdo_abort::kNoSubindex))
        return true;
      if (s != SdoStatus::kOk) return sdo_failed(comm, 1, false, s, abort);
      if ((cob & canopen::od::kCobIdNotValid) != 0) return true;
      return write(comm, 1, cob | canopen::od::kCobIdNotValid, 4) &&
             verify(comm, 1, cob | canopen::od::kCobIdNotValid, 4);
    }
    if (!read(comm, 1, cob)) return false;
    if ((cob & canopen::od::kCobIdNotValid) == 0 &&
        !write(comm, 1, cob | canopen::od::kCobIdNotValid, 4))
      return false;
    if (!write(comm, 2, type, 1)) return false;
    // Timing where given, while the PDO is disabled (sub 3 exists for TPDOs only).
    const bool tpdo = comm >= kTpdoCommunicationBase;
    if (tpdo && layout->inhibit_time_100us && !write(comm, 3, *layout->inhibit_time_100us, 2))
      return false;
    if (layout->event_timer_ms && !write(comm, 5, *layout->event_timer_ms, 2)) return false;
    if (!write(map, 0, 0, 1)) return false;
    std::array<std::uint32_t, 8> entries{};
    std::uint8_t count = 0;
    for (const PdoField& f : layout->fields) {
      if (count == entries.size()) break;
      std::uint16_t index = f.index;
      if (f.signal == PdoSignal::kPadding && index == 0)  // CiA 301 dummy entry
        index = f.size_bytes == 1 ? 0x0005 : (f.size_bytes == 2 ? 0x0006 : 0x0007);
      entries[count] = canopen::od::mapping_entry(index, f.subindex,
                                                  static_cast<std::uint8_t>(f.size_bytes * 8));
      if (!write(map, static_cast<std::uint8_t>(count + 1), entries[count], 4)) return false;
      ++count;
    }
    const std::uint32_t target =
        layout->cob_id(id) | (count == 0 ? canopen::od::kCobIdNotValid : 0u);
    if (!write(map, 0, count, 1) || !write(comm, 1, target, 4)) return false;
    if (!verify(comm, 1, target, 4) || !verify(comm, 2, type, 1) || !verify(map, 0, count, 1))
      return false;
    if (tpdo && layout->inhibit_time_100us && !verify(comm, 3, *layout->inhibit_time_100us, 2))
      return false;
    if (layout->event_timer_ms && !verify(comm, 5, *layout->event_timer_ms, 2)) return false;
    for (std::uint8_t k = 0; k < count; ++k)
      if (!verify(map, static_cast<std::uint8_t>(k + 1), entries[k], 4)) return false;
    return true;
  };
  using canopen::od::kRpdoCommunication;
  using canopen::od::kRpdoMapping;
  using canopen::od::kTpdoCommunication;
  using canopen::od::kTpdoMapping;
  if (!configure_pdo(kTpdoCommunication, kTpdoMapping, &settings_.tpdo1, 1) ||
      !configure_pdo(kTpdoCommunication + 1, kTpdoMapping + 1, &settings_.tpdo2, 1) ||
      !configure_pdo(kRpdoCommunication, kRpdoMapping, &settings_.rpdo1, 255))
    return false;
  for (std::uint16_t k = 2; k < 4; ++k)
    if (!configure_pdo(kTpdoCommunication + k, kTpdoMapping + k, nullptr, 0)) return false;
  for (std::uint16_t k = 1; k < 4; ++k)
    if (!configure_pdo(kRpdoCommunication + k, kRpdoMapping + k, nullptr, 0)) return false;

  // The drive's own RPDO timeout where the configuration names its object, then the vendor
  // objects in order.
  if (const auto& o = settings_.drive_rpdo_timeout_object) {
    if (!write(o->index, o->subindex, settings_.drive_rpdo_timeout_ms, o->size) ||
        !verify(o->index, o->subindex, settings_.drive_rpdo_timeout_ms, o->size))
      return false;
  }
  for (const DriveObject& o : settings_.drive_objects) {
    if (!o.applies_to(id)) continue;
    if (!write(o.object.index, o.object.subindex, o.value, o.object.size) ||
        !verify(o.object.index, o.object.subindex, o.value, o.object.size))
      return false;
  }

  // Heartbeats and mode.
  const std::uint32_t consumer = (static_cast<std::uint32_t>(settings_.master_node_id) << 16) |
                                 settings_.heartbeat_consumer_ms;
  const auto mode = static_cast<std::uint8_t>(settings_.operation_mode);
  if (!write(canopen::od::kProducerHeartbeatTime, 0, settings_.heartbeat_producer_ms, 2) ||
      !verify(canopen::od::kProducerHeartbeatTime, 0, settings_.heartbeat_producer_ms, 2) ||
      !write(canopen::od::kConsumerHeartbeatTime, 1, consumer, 4) ||
      !verify(canopen::od::kConsumerHeartbeatTime, 1, consumer, 4) ||
      !write(canopen::od::kModesOfOperation, 0, mode, 1) ||
      !verify(canopen::od::kModesOfOperation, 0, mode, 1))
    return false;
  std::uint32_t display = 0;
  if (!read(canopen::od::kModesOfOperationDisplay, 0, display)) return false;
  if ((display & 0xFF) != mode)
    return mismatch(StartUpStatus::kModeMismatch, canopen::od::kModesOfOperationDisplay, 0, mode,
                    display & 0xFF);
  return read(canopen::od::kMotorRatedTorque, 0, n.rated_torque_mNm);
}

StartUpResult CanopenMaster::start_up() {
  StartUpResult result;
  started_ = false;
  if (access_active_) end_object_access(SdoStatus::kUnexpected);  // the drives restart
  while (drain(bus_.now_ns(), false) == rx_.size()) {
  }  // whatever was said before the reset is stale
  const std::int64_t boot_timeout = static_cast<std::int64_t>(settings_.boot_timeout_ms) * kMs;
  for (auto& n : nodes_) {
    const std::uint8_t id = n.node_id;
    n = NodeStatus{};
    n.node_id = id;
  }
  for (auto& fb : feedback_) fb = DriveFeedback{};
  if (settings_.reset_nodes_on_start) send_nmt(NmtCommand::kResetNode, 0);
  if (!wait_for(bus_.now_ns() + boot_timeout, &CanopenMaster::all_booted)) {
    // Without a reset, a node already running shows up by its heartbeat instead.
    for (auto& n : nodes_) {
      if (n.boot_up_seen || n.last_heartbeat_ns != 0) continue;
      result.status = StartUpStatus::kBootTimeout;
      result.node_id = n.node_id;
      return result;
    }
  }
  for (auto& n : nodes_)
    if (!configure_drive(n, result)) return result;
  send_nmt(NmtCommand::kStart, 0);
  if (!wait_for(bus_.now_ns() + boot_timeout, &CanopenMaster::all_operational)) {
    for (const auto& n : nodes_) {
      if (n.nmt == NmtState::kOperational) continue;
      result.status = StartUpStatus::kNotOperational;
      result.node_id = n.node_id;
      return result;
    }
  }
  next_heartbeat_ns_ = 0;
  started_ = true;
  return result;
}

}  // namespace cablecue::drivers
