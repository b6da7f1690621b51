#include "qp_dump.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace cablecue::tools {

namespace {

using nlohmann::json;

double finite_bound(double v) {
  return std::clamp(v, -qp::kInfiniteBound, qp::kInfiniteBound);
}

json vector_json(const Eigen::VectorXd& v, bool bound = false) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(bound ? finite_bound(v(i)) : v(i));
  return a;
}

json index_json(const Eigen::VectorXi& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

json matrix_json(const Eigen::MatrixXd& m) {
  json rows = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(std::move(row));
  }
  return rows;
}

// Reading: every failure throws Malformed with the JSON path, what was expected and what came.
struct Malformed : std::runtime_error {
  using std::runtime_error::runtime_error;
};

const char* kind(const json& j) {
  switch (j.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::object:
      return "an object";
    case json::value_t::array:
      return "a list";
    case json::value_t::string:
      return "a string";
    case json::value_t::boolean:
      return "a boolean";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
      return "an integer";
    case json::value_t::number_float:
      return "a number";
    default:
      return "something else";
  }
}

[[noreturn]] void fail(const std::string& path, const std::string& expected,
                       const std::string& got) {
  throw Malformed(path + ": expected " + expected + ", got " + got);
}

const json& member(const json& obj, const std::string& path, const char* key) {
  const auto it = obj.find(key);
  if (it == obj.end())
    fail(path.empty() ? std::string(key) : path + "." + key, "a value", "nothing (missing key)");
  return *it;
}

double number(const json& j, const std::string& path) {
  if (!j.is_number()) fail(path, "a number", kind(j));
  return j.get<double>();
}

const json& list(const json& j, const std::string& path, std::size_t n) {
  if (!j.is_array()) fail(path, "a list of " + std::to_string(n), kind(j));
  if (j.size() != n)
    fail(path, "a list of " + std::to_string(n), "a list of " + std::to_string(j.size()));
  return j;
}

Eigen::VectorXd read_vector(const json& j, const std::string& path, Eigen::Index n) {
  list(j, path, static_cast<std::size_t>(n));
  Eigen::VectorXd v(n);
  for (Eigen::Index i = 0; i < n; ++i)
    v(i) = number(j[static_cast<std::size_t>(i)], path + "[" + std::to_string(i) + "]");
  return v;
}

Eigen::VectorXi read_indices(const json& j, const std::string& path, Eigen::Index n, int range) {
  list(j, path, static_cast<std::size_t>(n));
  Eigen::VectorXi v(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const json& e = j[static_cast<std::size_t>(i)];
    const std::string at = path + "[" + std::to_string(i) + "]";
    if (!e.is_number_integer()) fail(at, "an integer index", kind(e));
    const auto value = e.get<long long>();
    if (value < 0 || value >= range)
      fail(at, "an index in [0, " + std::to_string(range) + ")", std::to_string(value));
    v(i) = static_cast<int>(value);
  }
  return v;
}

Eigen::MatrixXd read_matrix(const json& j, const std::string& path, Eigen::Index rows,
                            Eigen::Index cols) {
  list(j, path, static_cast<std::size_t>(rows));
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i)
    m.row(i) =
        read_vector(j[static_cast<std::size_t>(i)], path + "[" + std::to_string(i) + "]", cols)
            .transpose();
  return m;
}

// Length of a list member (to infer dimensions), 0 when absent at the terminal stage.
Eigen::Index list_length(const json& obj, const std::string& path, const char* key) {
  const json& j = member(obj, path, key);
  if (!j.is_array()) fail(path + "." + key, "a list", kind(j));  // path is never empty here
  return static_cast<Eigen::Index>(j.size());
}

qp::OcpQp parse(const json& root) {
  if (!root.is_object()) fail("(root)", "an object", kind(root));
  const json& jn = member(root, "", "N");
  if (!jn.is_number_integer()) fail("N", "an integer", kind(jn));
  const long long n_ll = jn.get<long long>();
  if (n_ll < 1 || n_ll > 100000) fail("N", "an integer ≥ 1", std::to_string(n_ll));
  const int n = static_cast<int>(n_ll);
  const json& jx0 = member(root, "", "x0");
  if (!jx0.is_array()) fail("x0", "a list", kind(jx0));
  const json& jst = member(root, "", "stages");
  list(jst, "stages", static_cast<std::size_t>(n + 1));

  qp::OcpQpDims d;
  d.horizon = n;
  for (int k = 0; k <= n; ++k) {
    const json& s = jst[static_cast<std::size_t>(k)];
    const std::string at = "stages[" + std::to_string(k) + "]";
    if (!s.is_object()) fail(at, "an object", kind(s));
    d.nx.push_back(static_cast<int>(list_length(s, at, "q")));
    d.nu.push_back(k < n ? static_cast<int>(list_length(s, at, "r")) : 0);
    d.nbx.push_back(static_cast<int>(list_length(s, at, "idxbx")));
    d.nbu.push_back(k < n ? static_cast<int>(list_length(s, at, "idxbu")) : 0);
    d.ns.push_back(0);
  }
  if (d.nx[0] != static_cast<int>(jx0.size()))
    fail("x0", "a list of " + std::to_string(d.nx[0]) + " (the length of stages[0].q)",
         "a list of " + std::to_string(jx0.size()));
  if (const std::string why = d.validate(); !why.empty()) fail("stages", "valid sizes", why);

  qp::OcpQp qp(d);
  qp.x0 = read_vector(jx0, "x0", d.nx[0]);
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    const json& s = jst[ks];
    qp::OcpQpStage& st = qp.stages[ks];
    const std::string at = "stages[" + std::to_string(k) + "]";
    const int nx = d.nx[ks], nu = d.nu[ks];
    st.Q = read_matrix(member(s, at, "Q"), at + ".Q", nx, nx);
    st.q = read_vector(member(s, at, "q"), at + ".q", nx);
    st.idxbx = read_indices(member(s, at, "idxbx"), at + ".idxbx", d.nbx[ks], nx);
    st.lbx = read_vector(member(s, at, "lbx"), at + ".lbx", d.nbx[ks]);
    st.ubx = read_vector(member(s, at, "ubx"), at + ".ubx", d.nbx[ks]);
    if (k < n) {
      const int nx1 = d.nx[ks + 1];
      st.A = read_matrix(member(s, at, "A"), at + ".A", nx1, nx);
      st.B = read_matrix(member(s, at, "B"), at + ".B", nx1, nu);
      st.b = read_vector(member(s, at, "b"), at + ".b", nx1);
      st.S = read_matrix(member(s, at, "S"), at + ".S", nu, nx);
      st.R = read_matrix(member(s, at, "R"), at + ".R", nu, nu);
      st.r = read_vector(member(s, at, "r"), at + ".r", nu);
      st.idxbu = read_indices(member(s, at, "idxbu"), at + ".idxbu", d.nbu[ks], nu);
      st.lbu = read_vector(member(s, at, "lbu"), at + ".lbu", d.nbu[ks]);
      st.ubu = read_vector(member(s, at, "ubu"), at + ".ubu", d.nbu[ks]);
    }
  }
  if (const std::string why = qp.validate(); !why.empty()) fail("stages", "a valid QP", why);
  return qp;
}

}  // namespace

std::string qp_dump_string(const qp::OcpQp& qp) {
  const int n = qp.horizon();
  json root;
  root["N"] = n;
  root["x0"] = vector_json(qp.x0);
  json stages = json::array();
  for (int k = 0; k <= n; ++k) {
    const qp::OcpQpStage& s = qp.stages[static_cast<std::size_t>(k)];
    json js;
    if (k < n) {
      js["A"] = matrix_json(s.A);
      js["B"] = matrix_json(s.B);
      js["b"] = vector_json(s.b);
    }
    js["Q"] = matrix_json(s.Q);
    if (k < n) {
      js["S"] = matrix_json(s.S);
      js["R"] = matrix_json(s.R);
    }
    js["q"] = vector_json(s.q);
    if (k < n) js["r"] = vector_json(s.r);
    js["idxbx"] = index_json(s.idxbx);
    js["lbx"] = vector_json(s.lbx, true);
    js["ubx"] = vector_json(s.ubx, true);
    if (k < n) {
      js["idxbu"] = index_json(s.idxbu);
      js["lbu"] = vector_json(s.lbu, true);
      js["ubu"] = vector_json(s.ubu, true);
    }
    stages.push_back(std::move(js));
  }
  root["stages"] = std::move(stages);
  return root.dump();
}

bool write_qp_dump(const std::filesystem::path& path, const qp::OcpQp& qp, std::string& error) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) {
    error = path.string() + ": cannot open for writing";
    return false;
  }
  out << qp_dump_string(qp) << '\n';
  out.close();
  if (!out) {
    error = path.string() + ": write failed";
    return false;
  }
  return true;
}

std::optional<qp::OcpQp> parse_qp_dump(const std::string& text, const std::string& source,
                                       std::string& error) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    error = source + ": JSON syntax error at byte " + std::to_string(e.byte) + ": " + e.what();
    return std::nullopt;
  }
  try {
    return parse(root);
  } catch (const Malformed& e) {
    error = source + ": " + e.what();
  } catch (const std::exception& e) {  // e.g. a number out of range for the conversion
    error = source + ": " + e.what();
  }
  return std::nullopt;
}

std::optional<qp::OcpQp> read_qp_dump(const std::filesystem::path& path, std::string& error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = path.string() + ": cannot open for reading";
    return std::nullopt;
  }
  std::ostringstream text;
  text << in.rdbuf();
  return parse_qp_dump(text.str(), path.string(), error);
}

bool list_qp_dumps(const std::vector<std::string>& directories,
                   std::vector<std::filesystem::path>& files, std::string& error) {
  for (const std::string& d : directories) {
    std::error_code ec;
    if (!std::filesystem::is_directory(d, ec)) {
      error = d + ": not a directory";
      return false;
    }
    std::vector<std::filesystem::path> in_dir;
    for (const auto& e : std::filesystem::directory_iterator(d, ec))
      if (e.is_regular_file() && e.path().extension() == ".json") in_dir.push_back(e.path());
    std::sort(in_dir.begin(), in_dir.end());
    files.insert(files.end(), in_dir.begin(), in_dir.end());
  }
  return true;
}

}  // namespace cablecue::tools
