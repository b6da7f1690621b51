// The engineer's access to the drives' objects and NMT states (cablecuectl sdo / nmt).
#include <cstdio>
#include <string>

#include "cablecue/daemon/daemon.hpp"

namespace cablecue::daemon {

namespace {

using nlohmann::json;

std::string hex(std::uint32_t value, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, static_cast<unsigned>(value));
  return buf;
}

/// "node 3: SDO read 0x6041:00" (what the request did, for replies and the log).
std::string what(const CommandRequest& request) {
  char buf[48];
  std::snprintf(
      buf, sizeof buf, "node %u: SDO %s 0x%04X:%02X", static_cast<unsigned>(request.sdo.node),
      request.kind == CommandKind::kSdoWrite ? "write" : "read",
      static_cast<unsigned>(request.sdo.index), static_cast<unsigned>(request.sdo.subindex));
  return buf;
}

/// The data as the request's type reads it: unsigned, sign-extended or a string.
json typed_value(SdoValueType type, const drivers::ObjectAccessResult& r) {
  if (type == SdoValueType::kString) return std::string(r.text.data(), r.text_size);
  const std::uint8_t size = size_of(type);
  const std::uint32_t mask = size >= 4 ? 0xFFFFFFFFu : (1u << (8 * size)) - 1u;
  const std::uint32_t raw = r.value & mask;
  if (type == SdoValueType::kI8) return static_cast<std::int8_t>(raw);
  if (type == SdoValueType::kI16) return static_cast<std::int16_t>(raw);
  if (type == SdoValueType::kI32) return static_cast<std::int32_t>(raw);
  return raw;
}

drivers::canopen::NmtCommand nmt_command(NmtRequest request) {
  switch (request) {
    case NmtRequest::kStart:
      return drivers::canopen::NmtCommand::kStart;
    case NmtRequest::kStop:
      return drivers::canopen::NmtCommand::kStop;
    case NmtRequest::kReset:
      return drivers::canopen::NmtCommand::kResetNode;
  }
  return drivers::canopen::NmtCommand::kStart;
}

}  // namespace

CommandReply Daemon::handle_drive_access(const CommandRequest& request) {
  const SdoRequest& q = request.sdo;
  CycleRequest r;
  if (request.kind == CommandKind::kNmt) {
    r.kind = CycleRequest::Kind::kNmt;
    r.nmt = nmt_command(request.nmt);
    r.nmt_node = q.node;
  } else {
    r.kind = CycleRequest::Kind::kObjectAccess;
    r.access.node = q.node;
    r.access.index = q.index;
    r.access.subindex = q.subindex;
    r.access.write = request.kind == CommandKind::kSdoWrite;
    r.access.size = size_of(q.type);
    r.access.value = static_cast<std::uint32_t>(q.value);  // two's complement for negatives
    r.access.text = q.type == SdoValueType::kString;
  }
  // Every try of the request, and the segments of the longest string, may take the timeout.
  const drivers::CanSettings& can = configuration_.can;
  const double timeout_s =
      1.0 + 1e-3 * can.sdo_timeout_ms *
                static_cast<double>(can.sdo_retries + 1 + drivers::kObjectTextMax / 7 + 1);
  const Acknowledgement a = post_and_wait(r, timeout_s);
  if (!a.received) return CommandReply::failure("the control cycle did not answer");
  if (!a.accepted) return CommandReply::failure(to_string(a.detail));
  // The command server journals each request with its arguments and outcome.
  if (request.kind == CommandKind::kNmt) {
    return CommandReply::success({{"node", q.node}, {"nmt", to_string(request.nmt)}});
  }
  const drivers::ObjectAccessResult& res = a.access;
  if (res.status != drivers::SdoStatus::kOk) {
    std::string error = what(request);
    if (res.status == drivers::SdoStatus::kAborted)
      error += " aborted " + hex(res.abort_code, 8) + " (" +
               drivers::canopen::sdo_abort_text(res.abort_code) + ")";
    else
      error += " failed: " + std::string(drivers::to_string(res.status));
    return CommandReply::failure(error);
  }
  json data = {
      {"node", q.node}, {"index", q.index}, {"subindex", q.subindex}, {"type", to_string(q.type)}};
  if (request.kind == CommandKind::kSdoWrite) {
    data["value"] = q.value;
  } else {
    data["value"] = typed_value(q.type, res);
    if (q.type != SdoValueType::kString) data["raw"] = hex(res.value, 8);
    data["size"] = q.type == SdoValueType::kString ? res.text_size : res.size;
  }
  return CommandReply::success(data);
}

}  // namespace cablecue::daemon
