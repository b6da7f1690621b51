// Fuzz target: the command-socket request parser (command_protocol.hpp) on one request line.
// Any line is either refused with a message or parsed into a request whose weights are finite
// and valid; a parsed request survives its own serialisation; replies are well-formed JSON that
// cablecuectl's reply parser reads back, whatever bytes an error message echoes.
#include <string>
#include <string_view>

#include "cablecue/daemon/command_protocol.hpp"
#include "fuzz_input.hpp"
#include "fuzz_targets.hpp"

namespace cablecue::fuzz {

namespace {

using namespace cablecue::daemon;

// The given diagonals, applied to valid weights, leave them valid.
bool weights_valid(const control::CostWeightsUpdate& w) {
  control::CostWeights applied;
  w.apply_to(applied);
  return applied.is_valid();
}

// The same diagonals given, with the same values.
bool same_weights(const control::CostWeightsUpdate& a, const control::CostWeightsUpdate& b) {
  control::CostWeights x, y;
  a.apply_to(x);
  b.apply_to(y);
  return a.given == b.given && x == y;
}

// The reply line reads back as a reply with the same outcome.
void check_reply(const CommandReply& reply, const CommandKind* kind) {
  const std::string line = format_command_reply(reply, kind);
  FUZZ_CHECK(line.find('\n') == std::string::npos);
  CommandReply back;
  std::string error;
  FUZZ_CHECK(parse_command_reply(line, back, error));
  FUZZ_CHECK(back.ok == reply.ok);
  FUZZ_CHECK(reply.ok || !back.error.empty());
}

}  // namespace

int fuzz_command_request(const std::uint8_t* data, std::size_t size) {
  // The server refuses longer lines before parsing (command_server.cpp).
  if (size > kDefaultMaxRequestBytes) return -1;
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  CommandRequest request;
  std::string error;
  if (!parse_command_request(line, request, error)) {
    FUZZ_CHECK(!error.empty());
    check_reply(CommandReply::failure(error), nullptr);  // the error may echo any bytes
  } else {
    if (request.kind == CommandKind::kSetWeights) {
      FUZZ_CHECK(!request.weights.empty());
      FUZZ_CHECK(weights_valid(request.weights));
    } else {
      FUZZ_CHECK(request.weights.empty());
    }
    const FaultInjection& f = request.injection;
    if (request.kind == CommandKind::kInject) {  // exactly one count, in range
      FUZZ_CHECK((f.qp_failures > 0) != (f.stall_us > 0));
      FUZZ_CHECK(f.qp_failures <= kMaxInjectedQpFailures && f.stall_us <= kMaxInjectedStallUs);
      FUZZ_CHECK(f.stall_cycles >= 1 && f.stall_cycles <= kMaxInjectedStallCycles);
    } else {
      FUZZ_CHECK(f.qp_failures == 0 && f.stall_us == 0 && f.stall_cycles == 1);
    }
    CommandRequest again;
    FUZZ_CHECK(parse_command_request(command_request_json(request).dump(), again, error));
    FUZZ_CHECK(again.kind == request.kind);
    FUZZ_CHECK(same_weights(again.weights, request.weights));
    FUZZ_CHECK(again.injection.qp_failures == f.qp_failures &&
               again.injection.stall_us == f.stall_us &&
               again.injection.stall_cycles == f.stall_cycles);
    // sdo / nmt: what was validated comes back the same; a write's value fits its type.
    const SdoRequest& q = request.sdo;
    FUZZ_CHECK(again.sdo.node == q.node && again.sdo.index == q.index &&
               again.sdo.subindex == q.subindex && again.sdo.type == q.type &&
               again.sdo.value == q.value && again.nmt == request.nmt);
    if (request.kind == CommandKind::kSdoRead || request.kind == CommandKind::kSdoWrite)
      FUZZ_CHECK(q.node >= 1 && q.node <= 127);
    if (request.kind == CommandKind::kSdoWrite) {
      FUZZ_CHECK(q.type != SdoValueType::kString);
      const int bits = 8 * size_of(q.type);
      const bool is_signed = q.type == SdoValueType::kI8 || q.type == SdoValueType::kI16 ||
                             q.type == SdoValueType::kI32;
      FUZZ_CHECK(is_signed ? q.value >= -(std::int64_t{1} << (bits - 1)) &&
                                 q.value < (std::int64_t{1} << (bits - 1))
                           : q.value >= 0 && q.value < (std::int64_t{1} << bits));
    }
    check_reply(CommandReply::success(), &request.kind);
  }
  // cablecuectl parses the daemon's replies with parse_command_reply: any line there too.
  CommandReply reply;
  if (parse_command_reply(line, reply, error)) {
    FUZZ_CHECK(reply.data.is_object());
    FUZZ_CHECK(!reply.data.contains("ok"));
  } else {
    FUZZ_CHECK(!error.empty());
  }
  return 0;
}

}  // namespace cablecue::fuzz
