// CiA 402 power state machine: statusword table (docs/can-protocol.md), master controlword choice,
// drive reaction, and the two driving each other to operation enabled and back.
#include <gtest/gtest.h>

#include "cablecue/drivers/cia402.hpp"

namespace cablecue::drivers::cia402 {
namespace {

TEST(Cia402, StatuswordTable) {
  EXPECT_EQ(decode_statusword(0x0040), State::kSwitchOnDisabled);
  EXPECT_EQ(decode_statusword(0x0250), State::kSwitchOnDisabled);  // extra bits outside the mask
  EXPECT_EQ(decode_statusword(0x0021), State::kReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0231), State::kReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0023), State::kSwitchedOn);
  EXPECT_EQ(decode_statusword(0x0027), State::kOperationEnabled);
  EXPECT_EQ(decode_statusword(0x1637), State::kOperationEnabled);
  EXPECT_EQ(decode_statusword(0x0007), State::kQuickStopActive);
  EXPECT_EQ(decode_statusword(0x0008), State::kFault);
  EXPECT_EQ(decode_statusword(0x0218), State::kFault);
  EXPECT_EQ(decode_statusword(0x000F), State::kFaultReactionActive);
  EXPECT_EQ(decode_statusword(0x0000), State::kNotReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0061), State::kUnknown);  // bit 5 and 6 with ready pattern
  for (State s : {State::kSwitchOnDisabled, State::kReadyToSwitchOn, State::kSwitchedOn,
                  State::kOperationEnabled, State::kQuickStopActive, State::kFault,
                  State::kFaultReactionActive})
    EXPECT_EQ(decode_statusword(encode_statusword(s)), s) << to_string(s);
}

TEST(Cia402, MasterStepsUpOneTransitionAtATime) {
  EXPECT_EQ(next_controlword(State::kSwitchOnDisabled, Target::kEnabled, false, 0), 0x06);
  EXPECT_EQ(next_controlword(State::kReadyToSwitchOn, Target::kEnabled, false, 0x06), 0x07);
  EXPECT_EQ(next_controlword(State::kSwitchedOn, Target::kEnabled, false, 0x07), 0x0F);
  EXPECT_EQ(next_controlword(State::kOperationEnabled, Target::kEnabled, false, 0x0F), 0x0F);
  EXPECT_EQ(next_controlword(State::kQuickStopActive, Target::kEnabled, false, 0x02), 0x00);
}

TEST(Cia402, MasterStepsDownAndQuickStops) {
  EXPECT_EQ(next_controlword(State::kOperationEnabled, Target::kDisabled, false, 0x0F), 0x07);
  EXPECT_EQ(next_controlword(State::kSwitchedOn, Target::kDisabled, false, 0x07), 0x06);
  EXPECT_EQ(next_controlword(State::kReadyToSwitchOn, Target::kDisabled, false, 0x06), 0x00);
  EXPECT_EQ(next_controlword(State::kOperationEnabled, Target::kQuickStop, false, 0x0F), 0x02);
  EXPECT_EQ(next_controlword(State::kQuickStopActive, Target::kQuickStop, false, 0x02), 0x02);
}

TEST(Cia402, FaultResetIsARisingEdge) {
  EXPECT_EQ(next_controlword(State::kFault, Target::kEnabled, false, 0x0F), 0x00);
  EXPECT_EQ(next_controlword(State::kFault, Target::kEnabled, true, 0x0F), 0x80);
  EXPECT_EQ(next_controlword(State::kFault, Target::kEnabled, true, 0x80), 0x00);
  // Drive side: only the edge resets.
  EXPECT_EQ(apply_controlword(State::kFault, 0x80, 0x00), State::kSwitchOnDisabled);
  EXPECT_EQ(apply_controlword(State::kFault, 0x80, 0x80), State::kFault);
  EXPECT_EQ(apply_controlword(State::kFault, 0x0F, 0x00), State::kFault);
}

TEST(Cia402, DriveTransitions) {
  EXPECT_EQ(apply_controlword(State::kSwitchOnDisabled, 0x06, 0), State::kReadyToSwitchOn);   // 2
  EXPECT_EQ(apply_controlword(State::kReadyToSwitchOn, 0x07, 0), State::kSwitchedOn);         // 3
  EXPECT_EQ(apply_controlword(State::kSwitchedOn, 0x0F, 0), State::kOperationEnabled);        // 4
  EXPECT_EQ(apply_controlword(State::kOperationEnabled, 0x07, 0), State::kSwitchedOn);        // 5
  EXPECT_EQ(apply_controlword(State::kSwitchedOn, 0x06, 0), State::kReadyToSwitchOn);         // 6
  EXPECT_EQ(apply_controlword(State::kReadyToSwitchOn, 0x00, 0), State::kSwitchOnDisabled);   // 7
  EXPECT_EQ(apply_controlword(State::kOperationEnabled, 0x06, 0), State::kReadyToSwitchOn);   // 8
  EXPECT_EQ(apply_controlword(State::kOperationEnabled, 0x00, 0), State::kSwitchOnDisabled);  // 9
  EXPECT_EQ(apply_controlword(State::kSwitchedOn, 0x00, 0), State::kSwitchOnDisabled);        // 10
  EXPECT_EQ(apply_controlword(State::kOperationEnabled, 0x02, 0), State::kQuickStopActive);   // 11
  EXPECT_EQ(apply_controlword(State::kQuickStopActive, 0x00, 0), State::kSwitchOnDisabled);   // 12
  EXPECT_EQ(apply_controlword(State::kQuickStopActive, 0x06, 0), State::kQuickStopActive);
  EXPECT_EQ(apply_controlword(State::kQuickStopActive, 0x0F, 0), State::kOperationEnabled);  // 16
  // Enable operation cannot skip states.
  EXPECT_EQ(apply_controlword(State::kSwitchOnDisabled, 0x0F, 0), State::kSwitchOnDisabled);
}

TEST(Cia402, MasterAndDriveReachEnabledInThreeCyclesAndComeBackInThree) {
  State drive = State::kSwitchOnDisabled;
  std::uint16_t cw = 0;
  int cycles = 0;
  while (drive != State::kOperationEnabled && cycles < 10) {
    const std::uint16_t next = next_controlword(drive, Target::kEnabled, false, cw);
    drive = apply_controlword(drive, next, cw);
    cw = next;
    ++cycles;
  }
  EXPECT_EQ(drive, State::kOperationEnabled);
  EXPECT_EQ(cycles, 3);
  cycles = 0;
  while (drive != State::kSwitchOnDisabled && cycles < 10) {
    const std::uint16_t next = next_controlword(drive, Target::kDisabled, false, cw);
    drive = apply_controlword(drive, next, cw);
    cw = next;
    ++cycles;
  }
  EXPECT_EQ(cycles, 3);
}

}  // namespace
}  // namespace cablecue::drivers::cia402
