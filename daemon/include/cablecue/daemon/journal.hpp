#pragma once
/// @file
/// cablecued's log in the systemd journal with structured fields: every message with its
/// priority, and the fields of the LogFields in scope on the logging thread, so that
/// `journalctl -u cablecued FAULT_CAUSE=pdo_missing` finds a fault's message. Used by the
/// daemon's non-real-time threads only (the cycle never logs).

#include <spdlog/sinks/base_sink.h>

#include <mutex>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace cablecue::daemon {

/// Journal fields added to the messages logged on this thread while it lives (nested scopes
/// add theirs). Names are journald's: A–Z, 0–9 and '_', not starting with '_'.
class LogFields {
 public:
  using Field = std::pair<std::string, std::string>;
  explicit LogFields(std::vector<Field> fields);
  ~LogFields();
  LogFields(const LogFields&) = delete;
  LogFields& operator=(const LogFields&) = delete;
  /// Every field in scope on this thread, outermost first.
  static std::vector<Field> current();

 private:
  std::size_t count_;
};

/// Whether `name` is a valid journal field name for LogFields.
bool valid_journal_field_name(std::string_view name);

/// The journal entry of one message: MESSAGE, PRIORITY (syslog 0–7 from the spdlog level),
/// SYSLOG_IDENTIFIER, then the fields in scope, as "NAME=value" strings.
std::vector<std::string> journal_entry(std::string_view message, spdlog::level::level_enum level,
                                       std::string_view identifier);

/// The sink: sd_journal_sendv of journal_entry() for every message.
class JournalSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  explicit JournalSink(std::string identifier) : identifier_(std::move(identifier)) {}

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override;
  void flush_() override {}

 private:
  std::string identifier_;
};

}  // namespace cablecue::daemon
