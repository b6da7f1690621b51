// libFuzzer target: the command-socket request parser (command_protocol.hpp). Any line must be
// either refused with a message or parsed into a request whose weights are finite and valid,
// and the reply formatting must never throw (run with ASan+UBSan).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "cablecue/daemon/command_protocol.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cablecue::daemon;
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  CommandRequest request;
  std::string error;
  const bool ok = parse_command_request(line, request, error);
  if (!ok) {
    if (error.empty()) std::abort();
    (void)format_command_reply(CommandReply::failure(error), nullptr);  // error may echo bytes
    return 0;
  }
  if (request.kind == CommandKind::kSetWeights) {
    const auto& w = request.weights;
    if (w.empty()) std::abort();
    if (w.output_weight && !(w.output_weight->allFinite() && w.output_weight->minCoeff() >= 0))
      std::abort();
    if (w.state_weight && !(w.state_weight->allFinite() && w.state_weight->minCoeff() >= 0))
      std::abort();
    if (w.terminal_state_weight &&
        !(w.terminal_state_weight->allFinite() && w.terminal_state_weight->minCoeff() >= 0))
      std::abort();
    if (w.input_weight && !(w.input_weight->allFinite() && w.input_weight->minCoeff() > 0))
      std::abort();
  }
  // A parsed request survives its own serialisation.
  CommandRequest again;
  if (!parse_command_request(command_request_json(request).dump(), again, error)) std::abort();
  if (again.kind != request.kind) std::abort();
  (void)format_command_reply(CommandReply::success(), &request.kind);
  return 0;
}
