#include "cablecue/config/document.hpp"

#include <yaml-cpp/eventhandler.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <fstream>
#include <sstream>
#include <system_error>

namespace cablecue::config {

const Section* Document::find(std::string_view name) const {
  const auto it = std::find_if(sections.begin(), sections.end(),
                               [&](const Section& s) { return s.name == name; });
  return it == sections.end() ? nullptr : &*it;
}

namespace {

namespace fs = std::filesystem;

/// Configuration files are a few kB; anything this large is not one.
constexpr std::size_t kMaxFileBytes = 1 << 20;

/// Counts documents without building them (yaml-cpp 0.7's LoadAll never ends on some invalid
/// inputs, e.g. a line starting with ',', so the count is capped).
class DocumentCounter final : public YAML::EventHandler {
 public:
  std::vector<YAML::Mark> starts;
  void OnDocumentStart(const YAML::Mark& mark) override { starts.push_back(mark); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

/// Start marks of the first `max_documents` documents of `text`.
std::vector<YAML::Mark> document_marks(const std::string& text, std::size_t max_documents) {
  std::istringstream stream(text);
  YAML::Parser parser(stream);
  DocumentCounter counter;
  while (counter.starts.size() < max_documents && parser.HandleNextDocument(counter)) {
  }
  return counter.starts;
}

/// Where a file was included from (none for the entry file).
struct Origin {
  bool included = false;
  SourceLocation where;
};

class DocumentLoader {
 public:
  DocumentLoader(Document& document, Diagnostics& diagnostics)
      : document_(document), diagnostics_(diagnostics), context_{diagnostics, scratch_keys_} {}

  void load(const fs::path& path, const std::string& shown, const Origin& origin) {
    std::error_code ec;
    fs::path canonical = fs::weakly_canonical(path, ec);
    if (ec) {
      canonical = fs::absolute(path, ec).lexically_normal();
    }
    if (std::find(stack_.begin(), stack_.end(), canonical) != stack_.end()) {
      fail(origin, shown, "includes itself (include cycle)");
      return;
    }
    if (std::find(loaded_.begin(), loaded_.end(), canonical) != loaded_.end()) {
      fail(origin, shown, "is included twice");
      return;
    }
    std::string text;
    if (!read_file(path, text, origin, shown)) {
      return;
    }
    loaded_.push_back(canonical);
    document_.files.push_back(shown);

    YAML::Node root_node;
    std::vector<YAML::Mark> document_starts;
    try {
      root_node = YAML::Load(text);
      document_starts = document_marks(text, 2);
    } catch (const YAML::Exception& e) {
      diagnostics_.error(to_location(shown, e.mark), "", "YAML syntax error: " + e.msg);
      document_.complete = false;
      return;
    }
    if (document_starts.size() > 1) {
      diagnostics_.error(to_location(shown, document_starts[1]), "",
                         "expected one YAML document, got more");
    }
    if (root_node.IsNull()) {
      return;  // an empty file: no sections
    }
    const ValueNode root(root_node, "", shown, YAML::Mark(), context_);
    if (!root.is_map()) {
      root.expected("a map of sections");
      return;
    }

    std::vector<ValueNode> includes;
    bool include_seen = false;
    for (const auto& kv : root.node()) {
      const YAML::Node& key = kv.first;
      if (!key.IsScalar()) {
        diagnostics_.error(to_location(shown, key.Mark()), "",
                           "expected a section name, got a non-scalar key");
        continue;
      }
      const std::string& name = key.Scalar();
      if (name == kIncludeKey) {
        if (include_seen) {
          diagnostics_.error(to_location(shown, key.Mark()), name, "duplicate key");
          continue;
        }
        include_seen = true;
        collect_includes(ValueNode(kv.second, name, shown, key.Mark(), context_), includes);
        continue;
      }
      if (const Section* first = document_.find(name)) {
        const SourceLocation at = to_location(first->file, first->key_mark);
        diagnostics_.error(to_location(shown, key.Mark()), name,
                           "duplicate section (first defined at " + at.file + ':' +
                               std::to_string(at.line) + ':' + std::to_string(at.column) + ")");
        continue;
      }
      document_.sections.push_back({name, shown, key.Mark(), kv.second});
    }

    stack_.push_back(canonical);
    const fs::path dir = path.parent_path();
    const fs::path shown_dir = fs::path(shown).parent_path();
    for (const ValueNode& inc : includes) {
      const fs::path name(inc.scalar());
      const fs::path target = name.is_absolute() ? name : dir / name;
      const std::string target_shown =
          (name.is_absolute() ? name : shown_dir / name).lexically_normal().string();
      load(target, target_shown, Origin{true, inc.location()});
    }
    stack_.pop_back();
  }

 private:
  void collect_includes(const ValueNode& value, std::vector<ValueNode>& out) {
    constexpr std::string_view kExpected = "a file name or a list of file names";
    if (value.is_sequence()) {
      for (std::size_t i = 0; i < value.size(); ++i) {
        const ValueNode e = value.element(i);
        if (e.is_scalar() && !e.scalar().empty()) {
          out.push_back(e);
        } else {
          e.expected("a file name");
        }
      }
    } else if (value.is_scalar() && !value.scalar().empty()) {
      out.push_back(value);
    } else {
      value.expected(kExpected);
    }
  }

  bool read_file(const fs::path& path, std::string& text, const Origin& origin,
                 const std::string& shown) {
    std::error_code ec;
    const fs::file_status status = fs::status(path, ec);
    if (fs::is_directory(status)) {
      fail(origin, shown, "cannot be read: is a directory");
      return false;
    }
    // A device or FIFO (/dev/zero, /dev/stdin) could block or never end.
    if (!ec && !fs::is_regular_file(status)) {
      fail(origin, shown, "cannot be read: not a regular file");
      return false;
    }
    std::ifstream in(path, std::ios::binary);
    if (!in) {
      fail(origin, shown, "cannot be opened: " + std::generic_category().message(errno));
      return false;
    }
    text.clear();
    std::array<char, 4096> chunk;
    while (in.read(chunk.data(), chunk.size()) || in.gcount() > 0) {
      text.append(chunk.data(), static_cast<std::size_t>(in.gcount()));
      if (text.size() > kMaxFileBytes) {
        fail(origin, shown,
             "cannot be read: larger than " + std::to_string(kMaxFileBytes) + " bytes");
        return false;
      }
    }
    if (in.bad()) {
      fail(origin, shown, "cannot be read: " + std::generic_category().message(errno));
      return false;
    }
    return true;
  }

  void fail(const Origin& origin, const std::string& shown, const std::string& what) {
    document_.complete = false;
    if (origin.included) {
      diagnostics_.error(origin.where, std::string(kIncludeKey), shown + ' ' + what);
    } else {
      diagnostics_.error({shown, 0, 0}, "", "file " + what);
    }
  }

  Document& document_;
  Diagnostics& diagnostics_;
  KeyIndex scratch_keys_;
  ReadContext context_;
  std::vector<fs::path> stack_;
  std::vector<fs::path> loaded_;
};

}  // namespace

Document load_document(const std::filesystem::path& entry, Diagnostics& diagnostics) {
  Document document;
  try {
    DocumentLoader loader(document, diagnostics);
    loader.load(entry, entry.lexically_normal().string(), Origin{});
  } catch (const std::exception& e) {  // allocation failure or a filesystem error
    diagnostics.error({entry.string(), 0, 0}, "", std::string("cannot load: ") + e.what());
    document.complete = false;
  }
  return document;
}

}  // namespace cablecue::config
