#include "cablecue/config/validation.hpp"

namespace cablecue::config {

Validator::Validator(const KeyIndex& keys, Diagnostics& diagnostics)
    : keys_(&keys), diagnostics_(&diagnostics) {}

std::string Validator::got_suffix(std::string_view path) const {
  const KeyRecord* r = keys_->find(path);
  if (r == nullptr) {
    const std::size_t bracket = path.find('[');
    if (bracket != std::string_view::npos) {
      r = keys_->find(path.substr(0, bracket));
    }
  }
  return r != nullptr && !r->from_file ? " (default)" : "";
}

void Validator::expected(std::string_view path, std::string_view expected, std::string_view got) {
  error(path, "expected " + std::string(expected) + ", got " + std::string(got) + got_suffix(path));
}

void Validator::error(std::string_view path, std::string message) {
  diagnostics_->error(keys_->location(path), std::string(path), std::move(message));
}

void Validator::error(std::initializer_list<std::string_view> paths, std::string message) {
  std::string key;
  for (std::string_view p : paths) {
    if (!key.empty()) {
      key += ", ";
    }
    key += p;
  }
  const SourceLocation where =
      paths.size() > 0 ? keys_->location(*paths.begin()) : SourceLocation{};
  diagnostics_->error(where, std::move(key), std::move(message));
}

void Validator::warning(std::string_view path, std::string message) {
  diagnostics_->warning(keys_->location(path), std::string(path), std::move(message));
}

bool Validator::less(std::string_view a_path, double a, std::string_view b_path, double b) {
  if (a < b) {
    return true;
  }
  expected(a_path, "less than " + std::string(b_path) + " (" + format_real(b) + ")",
           format_real(a));
  return false;
}

bool Validator::at_most(std::string_view path, double value, double limit, std::string_view what) {
  if (value <= limit) {
    return true;
  }
  expected(path, "at most " + format_real(limit) + " (" + std::string(what) + ")",
           format_real(value));
  return false;
}

bool Validator::at_least(std::string_view path, double value, double limit, std::string_view what) {
  if (value >= limit) {
    return true;
  }
  expected(path, "at least " + format_real(limit) + " (" + std::string(what) + ")",
           format_real(value));
  return false;
}

}  // namespace cablecue::config
