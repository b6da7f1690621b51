#include "cablecue/daemon/journal.hpp"

#include <sys/uio.h>
#include <systemd/sd-journal.h>

namespace cablecue::daemon {
namespace {

thread_local std::vector<LogFields::Field> t_fields;

int syslog_priority(spdlog::level::level_enum level) {
  switch (level) {
    case spdlog::level::critical:
      return 2;
    case spdlog::level::err:
      return 3;
    case spdlog::level::warn:
      return 4;
    case spdlog::level::info:
      return 6;
    default:
      return 7;  // debug, trace
  }
}

}  // namespace

bool valid_journal_field_name(std::string_view name) {
  if (name.empty() || name.size() > 64 || name.front() == '_') return false;
  for (char c : name)
    if (!((c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_')) return false;
  return true;
}

LogFields::LogFields(std::vector<Field> fields) : count_(0) {
  for (auto& f : fields) {
    if (!valid_journal_field_name(f.first)) continue;  // journald would drop the entry
    t_fields.push_back(std::move(f));
    ++count_;
  }
}

LogFields::~LogFields() { t_fields.resize(t_fields.size() - count_); }

std::vector<LogFields::Field> LogFields::current() { return t_fields; }

std::vector<std::string> journal_entry(std::string_view message, spdlog::level::level_enum level,
                                       std::string_view identifier) {
  std::vector<std::string> entry;
  entry.reserve(3 + t_fields.size());
  entry.push_back("MESSAGE=" + std::string(message));
  entry.push_back("PRIORITY=" + std::to_string(syslog_priority(level)));
  entry.push_back("SYSLOG_IDENTIFIER=" + std::string(identifier));
  for (const auto& [name, value] : t_fields) entry.push_back(name + "=" + value);
  return entry;
}

void JournalSink::sink_it_(const spdlog::details::log_msg& msg) {
  const std::vector<std::string> entry = journal_entry(
      std::string_view(msg.payload.data(), msg.payload.size()), msg.level, identifier_);
  std::vector<iovec> iov(entry.size());
  for (std::size_t i = 0; i < entry.size(); ++i)
    iov[i] = iovec{const_cast<char*>(entry[i].data()), entry[i].size()};
  sd_journal_sendv(iov.data(), static_cast<int>(iov.size()));
}

}  // namespace cablecue::daemon
