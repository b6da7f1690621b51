// docs/configuration.md cannot drift from the configuration schema: the key tables of every
// section are parsed and compared with the keys the loader reads (shipped configuration and a
// configuration of built-in defaults), with is_live_key and with the built-in defaults.
//
// Doc format: a heading "## Section `NAME` ..." starts section NAME (up to the next "## "); every
// table in it whose header row starts with `key` lists keys relative to the section, one or more
// `backticked` keys per row, list elements written `list[].field`. The column `reload` says
// `live` or `restart`; the column `default` (or `shipped value` for machine) gives the default:
// when it is a plain value (a number, word, `""` or a list of those) it must equal the built-in
// one; one value for every key of the row, or one per key separated by commas.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstddef>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "cablecue/config/config_path.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/config/live_settings.hpp"
#include "cablecue/config/yaml_reader.hpp"

namespace cablecue::config {
namespace {

namespace fs = std::filesystem;

const fs::path kSourceDir = CABLECUE_SOURCE_DIR;
const fs::path kDocPath = kSourceDir / "docs" / "configuration.md";
constexpr std::string_view kDocName = "docs/configuration.md";

/// One documented key.
struct DocKey {
  int line = 0;              ///< 1-based line of its table row
  std::string default_cell;  ///< this key's part of the default column ("" if no such column)
  std::string reload_cell;
  bool has_default_column = false;
  bool has_reload_column = false;
};

struct Doc {
  std::map<std::string, DocKey> keys;  ///< full path ("daemon.reference.port")
  std::set<std::string> sections;      ///< sections with a heading
  std::vector<std::string> problems;   ///< malformed rows
};

std::string trim(std::string_view s) {
  const std::size_t b = s.find_first_not_of(" \t");
  if (b == std::string_view::npos) {
    return {};
  }
  const std::size_t e = s.find_last_not_of(" \t");
  return std::string(s.substr(b, e - b + 1));
}

/// Cells of a table row, split at '|' not escaped as "\|".
std::vector<std::string> table_cells(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  for (std::size_t i = 1; i < line.size(); ++i) {  // line[0] == '|'
    if (line[i] == '\\' && i + 1 < line.size() && line[i + 1] == '|') {
      cell += '|';
      ++i;
    } else if (line[i] == '|') {
      cells.push_back(trim(cell));
      cell.clear();
    } else {
      cell += line[i];
    }
  }
  return cells;
}

/// Splits at commas outside brackets.
std::vector<std::string> split_top_level(std::string_view text) {
  std::vector<std::string> parts;
  int depth = 0;
  std::string part;
  for (char c : text) {
    if (c == '[') {
      ++depth;
    } else if (c == ']') {
      --depth;
    }
    if (c == ',' && depth == 0) {
      parts.push_back(trim(part));
      part.clear();
    } else {
      part += c;
    }
  }
  parts.push_back(trim(part));
  return parts;
}

std::string replace_all(std::string text, std::string_view from, std::string_view to) {
  for (std::size_t at = text.find(from); at != std::string::npos;
       at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
  return text;
}

std::string without_backticks(std::string text) {
  std::erase(text, '`');
  return text;
}

Doc parse_doc(const fs::path& path) {
  Doc doc;
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  const std::regex section_heading(R"(^## Section `([a-z_]+)`)");
  const std::regex backticked("`([^`]+)`");
  std::string section;
  std::string line;
  int number = 0;
  int key_col = -1, default_col = -1, reload_col = -1;
  bool in_table = false;
  while (std::getline(in, line)) {
    ++number;
    const std::string where = std::string(kDocName) + ':' + std::to_string(number) + ": ";
    if (line.starts_with("## ")) {
      std::smatch m;
      section = std::regex_search(line, m, section_heading) ? m[1].str() : "";
      if (!section.empty()) {
        doc.sections.insert(section);
      }
      in_table = false;
      continue;
    }
    if (!line.starts_with("|")) {
      in_table = false;
      continue;
    }
    const std::vector<std::string> cells = table_cells(line);
    if (!in_table) {  // header row
      in_table = true;
      key_col = default_col = reload_col = -1;
      for (std::size_t i = 0; i < cells.size(); ++i) {
        const int col = static_cast<int>(i);
        if (cells[i] == "key") key_col = col;
        if (cells[i] == "default" || cells[i] == "shipped value") default_col = col;
        if (cells[i] == "reload") reload_col = col;
      }
      if (key_col == 0 && section.empty()) {
        doc.problems.push_back(where + "a key table outside a \"## Section `name`\" heading");
      }
      continue;
    }
    if (key_col != 0 || section.empty() || line.starts_with("|---")) {
      continue;
    }
    const std::string& key_cell = cells.at(0);
    std::vector<std::string> keys;
    for (auto it = std::sregex_iterator(key_cell.begin(), key_cell.end(), backticked);
         it != std::sregex_iterator(); ++it) {
      keys.push_back((*it)[1].str());
    }
    const std::string rest = std::regex_replace(key_cell, backticked, "");
    if (keys.empty() || rest.find_first_not_of(", ") != std::string::npos) {
      doc.problems.push_back(where + "key cell must be `key`, `key`, ...: got " + key_cell);
      continue;
    }
    std::vector<std::string> defaults(keys.size());
    if (default_col > 0 && default_col < static_cast<int>(cells.size())) {
      const std::vector<std::string> parts =
          split_top_level(cells[static_cast<std::size_t>(default_col)]);
      for (std::size_t k = 0; k < keys.size(); ++k) {
        defaults[k] = parts.size() == keys.size() ? parts[k]
                      : parts.size() == 1         ? parts[0]
                                                  : cells[static_cast<std::size_t>(default_col)];
      }
    }
    for (std::size_t k = 0; k < keys.size(); ++k) {
      DocKey entry;
      entry.line = number;
      entry.has_default_column = default_col > 0;
      entry.has_reload_column = reload_col > 0 && reload_col < static_cast<int>(cells.size());
      entry.default_cell = defaults[k];
      entry.reload_cell =
          entry.has_reload_column ? cells[static_cast<std::size_t>(reload_col)] : "";
      const std::string full = section + '.' + keys[k];
      if (!doc.keys.emplace(full, entry).second) {
        doc.problems.push_back(where + full + " is documented twice");
      }
    }
  }
  return doc;
}

/// "machine.cables[3].outlet" → "machine.cables[].outlet".
std::string documented_form(const std::string& path) {
  static const std::regex index(R"(\[[0-9]+\])");
  return std::regex_replace(path, index, "[]");
}

/// A plain value of the default column as a list of scalar texts (one for a scalar), or nullopt
/// when the cell is prose ("0.001 each", "docs/can-protocol.md", "[1, …, 8]").
std::optional<std::vector<std::string>> plain_value(const std::string& cell) {
  std::string text = replace_all(without_backticks(cell), "−", "-");
  if (text == "\"\"") {
    return std::vector<std::string>{""};
  }
  auto plain_scalar = [](const std::string& s) {
    static const std::regex token(R"(^[A-Za-z0-9_.+\-/:@]+$)");
    return std::regex_match(s, token);
  };
  if (text.starts_with('[') && text.ends_with(']')) {
    const std::string inner = trim(std::string_view(text).substr(1, text.size() - 2));
    std::vector<std::string> elements;
    if (inner.empty()) {
      return elements;
    }
    for (std::string& e : split_top_level(inner)) {
      if (!plain_scalar(e)) {
        return std::nullopt;
      }
      elements.push_back(std::move(e));
    }
    return elements;
  }
  if (!plain_scalar(text)) {
    return std::nullopt;
  }
  return std::vector<std::string>{text};
}

/// The canonical text of a KeyIndex value as the same list form.
std::vector<std::string> index_value(const std::string& value) {
  if (value.starts_with('[') && value.ends_with(']')) {
    const std::string inner = trim(std::string_view(value).substr(1, value.size() - 2));
    return inner.empty() ? std::vector<std::string>{} : split_top_level(inner);
  }
  return {value};
}

bool same_scalar(const std::string& a, const std::string& b) {
  if (a == b) {
    return true;
  }
  const std::optional<double> ra = parse_real(a), rb = parse_real(b);
  if (ra && rb) {
    return *ra == *rb;
  }
  const std::optional<IntegerValue> ia = parse_integer(a), ib = parse_integer(b);
  return ia && ib && ia->negative == ib->negative && ia->magnitude == ib->magnitude;
}

bool same_value(const std::vector<std::string>& doc, const std::vector<std::string>& built_in) {
  if (doc.size() != built_in.size()) {
    return false;
  }
  for (std::size_t i = 0; i < doc.size(); ++i) {
    if (!same_scalar(doc[i], built_in[i])) {
      return false;
    }
  }
  return true;
}

class ConfigDocs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    doc_ = new Doc(parse_doc(kDocPath));
    const auto shipped = load_configuration(kSourceDir / "config" / "cablecue.yaml");
    ASSERT_TRUE(shipped.ok()) << shipped.error_text();
    shipped_ = new Configuration(shipped.value());
    // Every section but machine from the built-in defaults.
    const fs::path dir =
        fs::temp_directory_path() / ("cablecue_test_config_docs_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    std::ofstream(dir / "cablecue.yaml")
        << "include: " << (kSourceDir / "config" / "machine.yaml").string() << '\n';
    const auto defaults = load_configuration(dir / "cablecue.yaml");
    fs::remove_all(dir);
    ASSERT_TRUE(defaults.ok()) << defaults.error_text();
    defaults_ = new Configuration(defaults.value());
  }
  static void TearDownTestSuite() {
    delete doc_;
    delete shipped_;
    delete defaults_;
  }

  /// Every key path the loader reads, in documented form, with one of its full paths.
  static std::map<std::string, std::string> read_keys() {
    std::map<std::string, std::string> keys;
    for (const Configuration* c : {shipped_, defaults_}) {
      for (const auto& [path, record] : c->keys.records()) {
        keys.emplace(documented_form(path), path);
      }
    }
    return keys;
  }

  static bool ready() { return doc_ != nullptr && shipped_ != nullptr && defaults_ != nullptr; }

  static std::string at(const DocKey& key) {
    return std::string(kDocName) + ':' + std::to_string(key.line) + ": ";
  }

  static Doc* doc_;
  static Configuration* shipped_;
  static Configuration* defaults_;
};
Doc* ConfigDocs::doc_ = nullptr;
Configuration* ConfigDocs::shipped_ = nullptr;
Configuration* ConfigDocs::defaults_ = nullptr;

TEST_F(ConfigDocs, TablesAreWellFormed) {
  ASSERT_TRUE(ready());
  for (const std::string& problem : doc_->problems) {
    ADD_FAILURE() << problem;
  }
  for (std::string_view section : section_names()) {
    EXPECT_TRUE(doc_->sections.contains(std::string(section)))
        << kDocName << ": no \"## Section `" << section << "`\" heading";
  }
  EXPECT_GT(doc_->keys.size(), 150u) << "the key tables were not found";
}

TEST_F(ConfigDocs, EveryKeyReadIsDocumented) {
  ASSERT_TRUE(ready());
  for (const auto& [key, example] : read_keys()) {
    EXPECT_TRUE(doc_->keys.contains(key))
        << key << (example != key ? " (read as " + example + ")" : std::string())
        << " is not documented in " << kDocName << ": add a row to the table of section `"
        << key.substr(0, key.find('.')) << "`";
  }
}

TEST_F(ConfigDocs, EveryDocumentedKeyExists) {
  ASSERT_TRUE(ready());
  const std::map<std::string, std::string> read = read_keys();
  for (const auto& [key, entry] : doc_->keys) {
    EXPECT_TRUE(read.contains(key))
        << at(entry) << key << " is documented but the loader reads no such key";
  }
}

TEST_F(ConfigDocs, ReloadColumnAgreesWithLiveKeys) {
  ASSERT_TRUE(ready());
  for (const auto& [key, entry] : doc_->keys) {
    if (!entry.has_reload_column) {
      ADD_FAILURE() << at(entry) << key << ": the table has no reload column";
      continue;
    }
    const bool live = is_live_key(key);
    EXPECT_EQ(entry.reload_cell, live ? "live" : "restart")
        << at(entry) << key << ": the reload column says '" << entry.reload_cell
        << "', is_live_key says " << (live ? "live" : "restart");
  }
  for (std::string_view key : live_keys()) {
    EXPECT_TRUE(doc_->keys.contains(std::string(key))) << key << " (live) is not documented";
  }
}

TEST_F(ConfigDocs, PlainDefaultsEqualTheBuiltInDefaults) {
  ASSERT_TRUE(ready());
  std::map<std::string, int> checked, keys_per_section;
  for (const auto& [key, entry] : doc_->keys) {
    const std::string section = key.substr(0, key.find('.'));
    ++keys_per_section[section];
    if (key.find("[]") != std::string::npos) {
      continue;  // list elements differ by index
    }
    EXPECT_TRUE(entry.has_default_column) << at(entry) << key << ": no default column";
    const std::optional<std::vector<std::string>> documented = plain_value(entry.default_cell);
    if (!documented) {
      EXPECT_NE(section, "daemon") << at(entry) << key << ": the default '" << entry.default_cell
                                   << "' is not a plain value (required in section daemon)";
      continue;
    }
    // The machine has no built-in defaults in the loader: its table gives the shipped values
    // (which test_config checks against default_machine()).
    const Configuration& source = section == "machine" ? *shipped_ : *defaults_;
    const KeyRecord* record = source.keys.find(key);
    if (record == nullptr) {
      ADD_FAILURE() << at(entry) << key << ": no built-in value recorded";
      continue;
    }
    EXPECT_TRUE(same_value(*documented, index_value(record->value)))
        << at(entry) << key << ": documented default '" << entry.default_cell
        << "', built-in default '" << record->value << "'";
    ++checked[section];
  }
  EXPECT_EQ(checked["daemon"], keys_per_section["daemon"]);
  EXPECT_GT(checked["controller"], 20);
  EXPECT_GT(checked["can"], 20);
}

// The checks themselves: a stale table is caught.
TEST(ConfigDocsParser, FindsRowsDefaultsAndReloadColumn) {
  const fs::path file = fs::temp_directory_path() /
                        ("cablecue_test_config_docs_parser_" + std::to_string(::getpid()) + ".md");
  std::ofstream(file) << "# x\n\n## Section `demo` → Demo\n\n"
                         "| key | unit | allowed | default | reload |\n"
                         "|---|---|---|---|---|\n"
                         "| `a`, `b` | m | `x` \\| `y` | [−1, 2], 3 | restart |\n"
                         "| `c[].d` | – | > 0 | 0.001 each | live |\n"
                         "| bad | – | – | 1 | restart |\n\n## Other\n\n| key | default |\n"
                         "|---|---|\n| `e` | 1 |\n";
  const Doc doc = parse_doc(file);
  fs::remove(file);
  ASSERT_EQ(doc.keys.size(), 3u);
  EXPECT_EQ(doc.keys.at("demo.a").line, 7);
  EXPECT_EQ(doc.keys.at("demo.a").default_cell, "[−1, 2]");
  EXPECT_EQ(doc.keys.at("demo.b").default_cell, "3");
  EXPECT_EQ(doc.keys.at("demo.c[].d").reload_cell, "live");
  ASSERT_EQ(doc.problems.size(), 2u);  // the key cell "bad", the table outside a section
  EXPECT_EQ(plain_value("[−1, 2]"), (std::vector<std::string>{"-1", "2"}));
  EXPECT_FALSE(plain_value("0.001 each"));
  EXPECT_FALSE(plain_value("[1, …, 8]"));
  EXPECT_EQ(plain_value("`\"\"`"), std::vector<std::string>{""});
  EXPECT_TRUE(same_value({"0x7F"}, {"127"}));
  EXPECT_TRUE(same_value({"1e-6"}, {"1e-06"}));
  EXPECT_FALSE(same_value({"-1", "2"}, {"-1", "2", "3"}));
  EXPECT_EQ(documented_form("machine.cables[3].outlet"), "machine.cables[].outlet");
}

}  // namespace
}  // namespace cablecue::config
