// Command protocol: every command parses, and every kind of bad request is refused with its
// exact message; replies are formatted and parsed back.
#include <gtest/gtest.h>

#include <string>

#include "cablecue/daemon/command_protocol.hpp"
#include "cablecue/daemon/telemetry.hpp"

namespace cablecue::daemon {
namespace {

std::string error_of(const std::string& line) {
  CommandRequest r;
  std::string error;
  EXPECT_FALSE(parse_command_request(line, r, error)) << line;
  return error;
}

CommandRequest parsed(const std::string& line) {
  CommandRequest r;
  std::string error;
  EXPECT_TRUE(parse_command_request(line, r, error)) << line << ": " << error;
  return r;
}

TEST(CommandProtocol, ParsesEveryCommand) {
  for (int i = 0; i < kCommandKindCount; ++i) {
    const auto kind = static_cast<CommandKind>(i);
    if (kind == CommandKind::kSetWeights || kind == CommandKind::kInject ||
        kind == CommandKind::kSdoRead || kind == CommandKind::kSdoWrite ||
        kind == CommandKind::kNmt)
      continue;  // they need keys: below
    const std::string name = to_string(kind);
    EXPECT_EQ(parsed(R"({"command":")" + name + R"("})").kind, kind);
    EXPECT_EQ(command_kind(name), kind);
  }
  EXPECT_EQ(std::string(to_string(CommandKind::kFaultReset)), "fault-reset");
  EXPECT_FALSE(command_kind("fault_reset").has_value());
}

TEST(CommandProtocol, ParsesSetWeightsPartiallyAcceptingIntegers) {
  const auto r = parsed(
      R"({"command":"set-weights","output_weight":[1,1,1,100,100,100.5],"input_weight":[0.01,0.01,0.01,0.01,0.01,0.01,0.01,2]})");
  EXPECT_EQ(r.kind, CommandKind::kSetWeights);
  EXPECT_EQ(r.weights.given,
            control::CostWeightsUpdate::kOutput | control::CostWeightsUpdate::kInput);
  EXPECT_EQ(r.weights.values.output(5), 100.5);
  EXPECT_EQ(r.weights.values.output(0), 1.0);
  EXPECT_EQ(r.weights.values.input(7), 2.0);
  // Applied, it changes the given diagonals only.
  control::CostWeights w;
  r.weights.apply_to(w);
  EXPECT_EQ(w.output(5), 100.5);
  EXPECT_EQ(w.input(7), 2.0);
  EXPECT_EQ(w.state, control::CostWeights{}.state);
  EXPECT_EQ(w.terminal_state, control::CostWeights{}.terminal_state);

  std::string zeros13 = "[0,0,0,0,0,0,0,0,0,0,0,0,0]";
  const auto s = parsed(R"({"command":"set-weights","state_weight":)" + zeros13 +
                        R"(,"terminal_state_weight":)" + zeros13 + "}");
  EXPECT_EQ(s.weights.given,
            control::CostWeightsUpdate::kState | control::CostWeightsUpdate::kTerminalState);
  EXPECT_EQ(s.weights.values.state, State::Zero());
}

TEST(CommandProtocol, RefusesMalformedRequestsWithExactMessages) {
  EXPECT_EQ(error_of("{\"command\":"),
            "invalid JSON: parse error at line 1, column 12: syntax error while parsing value - "
            "unexpected end of input; expected '[', '{', or a literal");
  EXPECT_EQ(error_of(R"(["status"])"), "request must be a JSON object, got array");
  EXPECT_EQ(error_of(R"("status")"), "request must be a JSON object, got string");
  EXPECT_EQ(error_of("{}"), "missing key 'command'");
  EXPECT_EQ(error_of(R"({"command":3})"), "key 'command': expected a string, got 3");
  EXPECT_EQ(error_of(R"({"command":null})"), "key 'command': expected a string, got null");
  EXPECT_EQ(error_of(R"({"command":"launch"})"),
            "unknown command 'launch'; expected one of: status, enable, start, stop, park, "
            "fault-reset, reload, set-weights, inject, home, disable, quick-stop, sdo-read, "
            "sdo-write, nmt");
  EXPECT_EQ(error_of(R"({"command":"status","verbose":true})"),
            "unknown key 'verbose' for command 'status'; allowed: command");
  EXPECT_EQ(error_of(R"({"command":"set-weights","outputweight":[1]})"),
            "unknown key 'outputweight' for command 'set-weights'; allowed: command, "
            "output_weight, state_weight, terminal_state_weight, input_weight");
}

TEST(CommandProtocol, RefusesBadWeightsNamingKeyExpectedAndGot) {
  EXPECT_EQ(error_of(R"({"command":"set-weights"})"),
            "command 'set-weights' needs at least one of: output_weight, state_weight, "
            "terminal_state_weight, input_weight");
  EXPECT_EQ(error_of(R"({"command":"set-weights","output_weight":[1,1,1,1,1]})"),
            "key 'output_weight': expected an array of 6 numbers, got an array of 5");
  EXPECT_EQ(error_of(R"({"command":"set-weights","output_weight":"1,1,1,1,1,1"})"),
            "key 'output_weight': expected an array of 6 numbers, got string");
  EXPECT_EQ(error_of(R"({"command":"set-weights","state_weight":{"r":1}})"),
            "key 'state_weight': expected an array of 13 numbers, got object");
  EXPECT_EQ(error_of(R"({"command":"set-weights","output_weight":[1,1,"1",1,1,1]})"),
            "key 'output_weight[2]': expected a number, got string");
  EXPECT_EQ(error_of(R"({"command":"set-weights","output_weight":[1,1,true,1,1,1]})"),
            "key 'output_weight[2]': expected a number, got boolean");
  EXPECT_EQ(error_of(R"({"command":"set-weights","output_weight":[1,1,1,1,-0.5,1]})"),
            "key 'output_weight[4]': expected a number >= 0, got -0.5");
  EXPECT_EQ(error_of(R"({"command":"set-weights","input_weight":[1,1,1,1,1,1,1,0]})"),
            "key 'input_weight[7]': expected a number > 0, got 0");
  // JSON cannot spell NaN or infinity: such numbers fail as JSON, naming the text.
  EXPECT_EQ(error_of(R"({"command":"set-weights","output_weight":[1,1,1,1,1,1e400]})"),
            "invalid JSON: number overflow parsing '1e400'");
  EXPECT_EQ(error_of(R"({"command":"set-weights","output_weight":[1,1,1,1,1,NaN]})").substr(0, 26),
            "invalid JSON: parse error ");
  // One bad key fails the whole request, even with good ones beside it.
  EXPECT_EQ(
      error_of(R"({"command":"set-weights","output_weight":[1,1,1,1,1,1],"input_weight":[1]})"),
      "key 'input_weight': expected an array of 8 numbers, got an array of 1");
}

TEST(CommandProtocol, InjectTakesExactlyOneCountInRange) {
  const auto q = parsed(R"({"command":"inject","qp_failures":12})");
  EXPECT_EQ(q.kind, CommandKind::kInject);
  EXPECT_EQ(q.injection.qp_failures, 12u);
  EXPECT_EQ(q.injection.stall_us, 0u);
  const auto s = parsed(R"({"command":"inject","stall_us":5000000})");
  EXPECT_EQ(s.injection.stall_us, 5000000u);
  EXPECT_EQ(s.injection.stall_cycles, 1u);
  const auto k = parsed(R"({"command":"inject","stall_us":60000,"stall_cycles":5})");
  EXPECT_EQ(k.injection.stall_cycles, 5u);
  EXPECT_EQ(parsed(command_request_json(k).dump()).injection.stall_cycles, 5u);
  EXPECT_EQ(error_of(R"({"command":"inject","qp_failures":2,"stall_cycles":5})"),
            "key 'stall_cycles' goes with stall_us");
  EXPECT_EQ(error_of(R"({"command":"inject","stall_us":60000,"stall_cycles":1001})"),
            "key 'stall_cycles': expected an integer in [1, 1000], got 1001");
  EXPECT_EQ(parsed(command_request_json(q).dump()).injection.qp_failures, 12u);
  EXPECT_EQ(error_of(R"({"command":"inject"})"),
            "command 'inject' needs exactly one of: qp_failures, stall_us, bad_setpoints, "
            "iteration_caps");
  EXPECT_EQ(error_of(R"({"command":"inject","qp_failures":1,"stall_us":1})"),
            "command 'inject' needs exactly one of: qp_failures, stall_us, bad_setpoints, "
            "iteration_caps");
  EXPECT_EQ(error_of(R"({"command":"inject","qp_failures":0})"),
            "key 'qp_failures': expected an integer in [1, 10000], got 0");
  EXPECT_EQ(error_of(R"({"command":"inject","qp_failures":-3})"),
            "key 'qp_failures': expected an integer in [1, 10000], got -3");
  EXPECT_EQ(error_of(R"({"command":"inject","qp_failures":18446744073709551615})"),
            "key 'qp_failures': expected an integer in [1, 10000], got 18446744073709551615");
  EXPECT_EQ(error_of(R"({"command":"inject","stall_us":2.5})"),
            "key 'stall_us': expected an integer in [1, 5000000], got 2.5");
  EXPECT_EQ(error_of(R"({"command":"inject","stall_us":5000001})"),
            "key 'stall_us': expected an integer in [1, 5000000], got 5000001");
  EXPECT_EQ(error_of(R"({"command":"inject","nan":1})"),
            "unknown key 'nan' for command 'inject'; allowed: command, qp_failures, stall_us, "
            "stall_cycles, bad_setpoints, iteration_caps");
  const auto b = parsed(R"({"command":"inject","bad_setpoints":2})");
  EXPECT_EQ(b.injection.bad_setpoints, 2u);
  EXPECT_EQ(parsed(command_request_json(b).dump()).injection.bad_setpoints, 2u);
  const auto c = parsed(R"({"command":"inject","iteration_caps":40})");
  EXPECT_EQ(parsed(command_request_json(c).dump()).injection.iteration_caps, 40u);
  EXPECT_EQ(error_of(R"({"command":"inject","bad_setpoints":1,"iteration_caps":1})"),
            "command 'inject' needs exactly one of: qp_failures, stall_us, bad_setpoints, "
            "iteration_caps");
  EXPECT_EQ(error_of(R"({"command":"inject","iteration_caps":0})"),
            "key 'iteration_caps': expected an integer in [1, 10000], got 0");
}

TEST(CommandProtocol, SdoAndNmtRequestsAreCheckedKeyByKey) {
  const auto r = parsed(R"({"command":"sdo-read","node":3,"index":24641,"subindex":0,"type":"u16"})");
  EXPECT_EQ(r.kind, CommandKind::kSdoRead);
  EXPECT_EQ(r.sdo.node, 3);
  EXPECT_EQ(r.sdo.index, 0x6041);
  EXPECT_EQ(r.sdo.type, SdoValueType::kU16);
  EXPECT_EQ(parsed(R"({"command":"sdo-read","node":1,"index":4120,"subindex":2})").sdo.type,
            SdoValueType::kU32);  // the default
  const auto w =
      parsed(R"({"command":"sdo-write","node":8,"index":8448,"subindex":1,"type":"i16","value":-5})");
  EXPECT_EQ(w.sdo.value, -5);
  EXPECT_EQ(w.sdo.type, SdoValueType::kI16);
  const auto n = parsed(R"({"command":"nmt","node":0,"nmt":"reset"})");
  EXPECT_EQ(n.nmt, NmtRequest::kReset);
  EXPECT_EQ(n.sdo.node, 0);

  EXPECT_EQ(error_of(R"({"command":"sdo-read","index":1,"subindex":0})"),
            "command 'sdo-read' needs key 'node'");
  EXPECT_EQ(error_of(R"({"command":"sdo-read","node":0,"index":1,"subindex":0})"),
            "key 'node': expected an integer in [1, 127], got 0");
  EXPECT_EQ(error_of(R"({"command":"sdo-read","node":1,"index":65536,"subindex":0})"),
            "key 'index': expected an integer in [0, 65535], got 65536");
  EXPECT_EQ(error_of(R"({"command":"sdo-read","node":1,"index":1,"subindex":"0"})"),
            "key 'subindex': expected an integer in [0, 255], got string");
  EXPECT_EQ(error_of(R"({"command":"sdo-read","node":1,"index":1,"subindex":0,"type":"u64"})"),
            "key 'type': expected one of u8, i8, u16, i16, u32, i32, string, got 'u64'");
  EXPECT_EQ(error_of(R"({"command":"sdo-write","node":1,"index":1,"subindex":0,"type":"u8","value":256})"),
            "key 'value': expected an integer in [0, 255], got 256");
  EXPECT_EQ(error_of(R"({"command":"sdo-write","node":1,"index":1,"subindex":0,"type":"i8","value":-129})"),
            "key 'value': expected an integer in [-128, 127], got -129");
  EXPECT_EQ(error_of(R"({"command":"sdo-write","node":1,"index":1,"subindex":0,"type":"u32","value":-1})"),
            "key 'value': expected an integer in [0, 4294967295], got -1");
  EXPECT_EQ(error_of(R"({"command":"sdo-write","node":1,"index":1,"subindex":0,"type":"string","value":1})"),
            "key 'type': sdo-write takes u8, i8, u16, i16, u32 or i32, got 'string'");
  EXPECT_EQ(error_of(R"({"command":"sdo-write","node":1,"index":1,"subindex":0,"value":1})"),
            "command 'sdo-write' needs key 'type'");
  EXPECT_EQ(error_of(R"({"command":"nmt","node":3,"nmt":"halt"})"),
            "key 'nmt': expected one of start, stop, reset, got 'halt'");
  EXPECT_EQ(error_of(R"({"command":"nmt","node":3,"nmt":"start","index":1})"),
            "unknown key 'index' for command 'nmt'; allowed: command, node, nmt");
}

TEST(CommandProtocol, RequestJsonRoundTrips) {
  CommandRequest r;
  r.kind = CommandKind::kSetWeights;
  r.weights.set_state(State::Constant(0.25));
  r.weights.set_input(Input::Constant(0.5));
  const auto back = parsed(command_request_json(r).dump());
  EXPECT_EQ(back.kind, CommandKind::kSetWeights);
  EXPECT_EQ(back.weights.given,
            control::CostWeightsUpdate::kState | control::CostWeightsUpdate::kInput);
  EXPECT_EQ(back.weights.values.state, State::Constant(0.25));
  EXPECT_EQ(back.weights.values.input, Input::Constant(0.5));
  CommandRequest status;
  EXPECT_EQ(command_request_json(status).dump(), R"({"command":"status"})");
}

TEST(CommandProtocol, RequestsTravelByValueThroughALockFreeQueue) {
  SpscRing<CommandRequest> queue(4);  // server thread → cycle thread
  CommandRequest r;
  r.kind = CommandKind::kSetWeights;
  r.weights.set_output((Vector6() << 1, 2, 3, 4, 5, 6).finished());
  ASSERT_TRUE(queue.push(r));
  CommandRequest out;
  ASSERT_TRUE(queue.pop(out));
  EXPECT_EQ(out.kind, CommandKind::kSetWeights);
  EXPECT_EQ(out.weights.given, control::CostWeightsUpdate::kOutput);
  EXPECT_EQ(out.weights.values.output, r.weights.values.output);
  EXPECT_FALSE(queue.pop(out));
}

TEST(CommandProtocol, FormatsAndParsesReplies) {
  const CommandKind kind = CommandKind::kStatus;
  EXPECT_EQ(format_command_reply(CommandReply::success({{"state", "holding"}}), &kind),
            R"({"command":"status","ok":true,"state":"holding"})");
  EXPECT_EQ(format_command_reply(CommandReply::failure("not allowed in state fault"), nullptr),
            R"({"error":"not allowed in state fault","ok":false})");
  // The handler's data may not override ok or command.
  EXPECT_EQ(format_command_reply(CommandReply::success({{"ok", false}, {"command", "x"}}), &kind),
            R"({"command":"status","ok":true})");

  CommandReply reply;
  std::string error;
  ASSERT_TRUE(
      parse_command_reply(R"({"ok":true,"command":"status","state":"running"})", reply, error));
  EXPECT_TRUE(reply.ok);
  EXPECT_EQ(reply.data["state"], "running");
  ASSERT_TRUE(parse_command_reply(R"({"ok":false,"error":"no"})", reply, error));
  EXPECT_FALSE(reply.ok);
  EXPECT_EQ(reply.error, "no");
  EXPECT_FALSE(parse_command_reply(R"({"state":1})", reply, error));
  EXPECT_EQ(error, "invalid reply from the daemon: expected an object with a boolean 'ok'");
  EXPECT_FALSE(parse_command_reply("garbage", reply, error));
}

}  // namespace
}  // namespace cablecue::daemon
