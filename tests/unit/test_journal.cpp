// cablecued's journal entries: the message with its priority and identifier, and the fields of
// the LogFields in scope (a fault's cause, code, reaction and its node or cable), so that
// `journalctl -u cablecued FAULT_CAUSE=pdo_missing` finds them.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "cablecue/daemon/daemon.hpp"
#include "cablecue/daemon/journal.hpp"

namespace cablecue::daemon {
namespace {

using Entry = std::vector<std::string>;

TEST(Journal, AnEntryCarriesTheFieldsInScopeOnItsThread) {
  EXPECT_EQ(journal_entry("hello", spdlog::level::info, "cablecued"),
            (Entry{"MESSAGE=hello", "PRIORITY=6", "SYSLOG_IDENTIFIER=cablecued"}));
  {
    LogFields outer(std::vector<LogFields::Field>{{"DAEMON_STATE", "fault"}});
    {
      LogFields inner({{"FAULT_CAUSE", "pdo_missing"}, {"bad-name", "x"}, {"_PID", "1"}});
      EXPECT_EQ(journal_entry("m", spdlog::level::err, "c"),
                (Entry{"MESSAGE=m", "PRIORITY=3", "SYSLOG_IDENTIFIER=c", "DAEMON_STATE=fault",
                       "FAULT_CAUSE=pdo_missing"}));
    }
    EXPECT_EQ(journal_entry("m", spdlog::level::critical, "c"),
              (Entry{"MESSAGE=m", "PRIORITY=2", "SYSLOG_IDENTIFIER=c", "DAEMON_STATE=fault"}));
  }
  EXPECT_EQ(journal_entry("m", spdlog::level::warn, "c").size(), 3u);
  EXPECT_EQ(journal_entry("m", spdlog::level::debug, "c")[1], "PRIORITY=7");
  EXPECT_TRUE(valid_journal_field_name("FAULT_NODE"));
  EXPECT_FALSE(valid_journal_field_name("fault_node"));
  EXPECT_FALSE(valid_journal_field_name("_SYSTEMD_UNIT"));
}

TEST(Journal, AFaultNamesItsNodeOrItsCable) {
  using F = std::vector<LogFields::Field>;
  EXPECT_EQ(fault_journal_fields(FaultCause::kPdoMissing, 5, 0, FaultReaction::kQuickStop),
            (F{{"FAULT_CAUSE", "pdo_missing"},
               {"FAULT_CODE", "0"},
               {"FAULT_REACTION", "quick_stop"},
               {"FAULT_NODE", "5"}}));
  EXPECT_EQ(
      fault_journal_fields(FaultCause::kEstimatorResidual, 2, 0, FaultReaction::kControlledStop),
      (F{{"FAULT_CAUSE", "estimator_residual"},
         {"FAULT_CODE", "0"},
         {"FAULT_REACTION", "controlled_stop"},
         {"FAULT_CABLE", "2"}}));
  EXPECT_EQ(fault_journal_fields(FaultCause::kCycleOverrun, -1, 0, FaultReaction::kMpcStop).size(),
            3u);
}

}  // namespace
}  // namespace cablecue::daemon
