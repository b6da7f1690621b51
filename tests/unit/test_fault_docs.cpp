// The operator's documentation of the faults is the daemon's own: every fault cause has a row in
// docs/operating.md's fault table and in docs/interfaces.md's code table, and what
// `cablecuectl status` tells the operator to do (fault_action) is that table's "to clear it"
// column, word for word (markdown links, code spans and emphasis removed).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cablecue/daemon/supervisor.hpp"

namespace cablecue::daemon {
namespace {

const std::filesystem::path kDocs = std::filesystem::path(CABLECUE_SOURCE_DIR) / "docs";

std::vector<std::string> cells_of(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream in(line.substr(1));
  while (std::getline(in, cell, '|')) {
    const auto b = cell.find_first_not_of(' ');
    const auto e = cell.find_last_not_of(' ');
    cells.push_back(b == std::string::npos ? "" : cell.substr(b, e - b + 1));
  }
  if (!cells.empty() && cells.back().empty()) cells.pop_back();
  return cells;
}

std::string plain(const std::string& markdown) {
  std::string s = std::regex_replace(markdown, std::regex(R"(\[([^\]]*)\]\([^)]*\))"), "$1");
  std::string out;
  for (char c : s)
    if (c != '`' && c != '*') out.push_back(c);
  return out;
}

/// Rows `| \`name\` | … |` of `file` with `columns` cells: name → cells.
std::map<std::string, std::vector<std::string>> rows(const std::string& file, std::size_t name_col,
                                                     std::size_t columns) {
  std::ifstream in(kDocs / file);
  EXPECT_TRUE(in) << file;
  std::map<std::string, std::vector<std::string>> out;
  const std::regex name(R"(^`([a-z_]+)`$)");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("| ", 0) != 0) continue;
    const auto cells = cells_of(line);
    std::smatch m;
    if (cells.size() == columns && std::regex_match(cells[name_col], m, name))
      out[m[1].str()] = cells;
  }
  return out;
}

constexpr int kLastCause = static_cast<int>(FaultCause::kOperatorQuickStop);

TEST(FaultDocs, EveryCauseHasItsRowAndTheOperatorIsToldWhatTheTableSays) {
  const auto operating = rows("operating.md", 0, 4);
  const auto interfaces = rows("interfaces.md", 1, 3);
  for (int c = 1; c <= kLastCause; ++c) {
    const auto cause = static_cast<FaultCause>(c);
    const std::string name = to_string(cause);
    ASSERT_NE(name, "unknown") << c;
    const auto row = operating.find(name);
    ASSERT_NE(row, operating.end()) << name << ": no row in docs/operating.md's fault table";
    EXPECT_EQ(fault_action(cause), plain(row->second[3])) << name;
    const auto code = interfaces.find(name);
    ASSERT_NE(code, interfaces.end()) << name << ": no row in docs/interfaces.md's code table";
    EXPECT_EQ(code->second[0], std::to_string(c)) << name;
  }
  EXPECT_STREQ(to_string(static_cast<FaultCause>(kLastCause + 1)), "unknown")
      << "a cause after operator_quick_stop: extend kLastCause and the docs";
  EXPECT_STREQ(fault_action(FaultCause::kNone), "");
}

}  // namespace
}  // namespace cablecue::daemon
