#pragma once
// Internal: dense kernels of the Riccati recursion on column-major blocks whose sizes are either
// compile-time constants (the cable robot) or runtime values (generic path). Every kernel works
// in place on preallocated storage; none allocates.

#include <cmath>

#include <Eigen/Core>

namespace cablecue::qp::detail {

/// Rows are padded to a multiple of this (one AVX-512 register of doubles).
inline constexpr int kPad = 8;
constexpr int round_up_to_pad(int n) {
  return (n + kPad - 1) / kPad * kPad;
}

/// Compile-time sizes of one stage for (NX, NU), or Dynamic.
template <int NX, int NU>
struct StageSizes {
  static constexpr bool kFixed = NX != Eigen::Dynamic && NU != Eigen::Dynamic;
  static constexpr int kNv = kFixed ? NX + NU : Eigen::Dynamic;  ///< [u; x]
  /// [u; x] padded; one spare row (index nv) carries the dynamics residual in the factorization.
  static constexpr int kNp = kFixed ? round_up_to_pad(NX + NU + 1) : Eigen::Dynamic;
  static constexpr int kNxp = kFixed ? round_up_to_pad(NX) : Eigen::Dynamic;
};

/// Mt = BAt · L with L lower triangular (n × n): column j = Σ_{l ≥ j} BAt.col(l) L(l, j).
template <int N, class MatBAt, class MatL, class MatMt>
inline void multiply_lower_right(const MatBAt& bat, const MatL& l, MatMt& mt, int n) {
  const auto nn = Eigen::fix<N>(n);
  for (int j = 0; j < nn; ++j) {
    mt.col(j).noalias() = bat.col(j) * l(j, j);
    for (int i = j + 1; i < nn; ++i) mt.col(j).noalias() += bat.col(i) * l(i, j);
  }
}

/// W.col(j) += Σ_l Mt.col(l) Mt(j, l) for j in [begin, end) (lower part of W += Mt Mtᵀ; the
/// rows above the diagonal are scratch).
template <int N, class MatMt, class MatW>
inline void add_outer_lower(const MatMt& mt, MatW& w, int n, int begin, int end) {
  const auto nn = Eigen::fix<N>(n);
  for (int j = begin; j < end; ++j)
    for (int l = 0; l < nn; ++l) w.col(j).noalias() += mt.col(l) * mt(j, l);
}

/// Left-looking Cholesky of columns [begin, end) of W in place (lower). Columns below
/// `definite_end` must have a positive finite pivot (inputs: R̃ positive definite) and make the
/// call fail otherwise; later columns (states) with a pivot ≤ rel_tol · their original diagonal are
/// set to zero (a positive semidefinite cost-to-go, as in BLASFEO's potrf). Returns success.
template <class MatW>
inline bool cholesky_lower(MatW& w, int begin, int end, int definite_end, double rel_tol) {
  constexpr double kHuge = 1e300;  // also rejects +inf and NaN (comparisons fail)
  for (int j = begin; j < end; ++j) {
    const double original = w(j, j);
    for (int l = begin; l < j; ++l) w.col(j).noalias() -= w.col(l) * w(j, l);
    const double d = w(j, j);
    const bool input = j < definite_end;
    if (d > 0.0 && (input || d > rel_tol * std::abs(original)) && d < kHuge) {
      const double s = std::sqrt(d);
      w.col(j) *= 1.0 / s;
      w(j, j) = s;
    } else if (input || !(d > -1e3 * std::abs(original) - 1.0)) {
      return false;  // not positive definite in the inputs, or non-finite
    } else {
      w.col(j).setZero();
    }
  }
  return true;
}

/// x ← L⁻¹ x for the lower-triangular leading n × n block of w (forward substitution).
template <int N, class MatW, class Vec>
inline void solve_lower(const MatW& w, Vec&& x, int n) {
  const auto nn = Eigen::fix<N>(n);
  for (int j = 0; j < nn; ++j) {
    const double xj = w(j, j) > 0.0 ? x(j) / w(j, j) : 0.0;
    x(j) = xj;
    for (int i = j + 1; i < nn; ++i) x(i) -= w(i, j) * xj;
  }
}

/// x ← L⁻ᵀ x for the lower-triangular leading n × n block of w (back substitution).
template <int N, class MatW, class Vec>
inline void solve_lower_transpose(const MatW& w, Vec&& x, int n) {
  const auto nn = Eigen::fix<N>(n);
  for (int j = nn - 1; j >= 0; --j) {
    double s = x(j);
    for (int i = j + 1; i < nn; ++i) s -= w(i, j) * x(i);
    x(j) = w(j, j) > 0.0 ? s / w(j, j) : 0.0;
  }
}

}  // namespace cablecue::qp::detail
