#pragma once
// Internal: register-blocked kernels for compile-time sizes, written on Eigen's packet math (so
// they use AVX-512, AVX or SSE as the build allows). Matrices are column-major with a
// compile-time leading dimension whose rows are padded to a multiple of the packet size; row
// ranges are given in packets. Nothing here allocates.

#include <cmath>
#include <type_traits>
#include <utility>

#include <Eigen/Core>

namespace cablecue::qp::detail::fixed {

/// f(std::integral_constant<int, I>) for I = 0 … N−1, unrolled at compile time.
template <class F, int... I>
inline void unroll_impl(F&& f, std::integer_sequence<int, I...>) {
  (f(std::integral_constant<int, I>{}), ...);
}
template <int N, class F>
inline void unroll(F&& f) {
  unroll_impl(f, std::make_integer_sequence<int, N>{});
}

using Packet = Eigen::internal::packet_traits<double>::type;
inline constexpr int kPs = Eigen::internal::packet_traits<double>::size;

inline Packet load(const double* p) {
  return Eigen::internal::ploadu<Packet>(p);
}
inline void store(double* p, const Packet& v) {
  Eigen::internal::pstoreu(p, v);
}
inline Packet broadcast(double v) {
  return Eigen::internal::pset1<Packet>(v);
}
inline Packet fma(const Packet& a, const Packet& b, const Packet& c) {
  return Eigen::internal::pmadd(a, b, c);
}

/// y[rows P0·ps … P1·ps) (+)= Σ_{c<NC} a(:, c) x[c]; a has leading dimension LD. Two sets of
/// accumulators break the dependency chains.
template <int LD, int P0, int P1, int NC, bool kAccumulate>
[[gnu::always_inline]] inline void gemv(const double* a, const double* x, double* y) {
  constexpr int P = P1 - P0;
  Packet acc0[P], acc1[P];
  for (int p = 0; p < P; ++p) {
    acc0[p] = kAccumulate ? load(y + (P0 + p) * kPs) : broadcast(0.0);
    acc1[p] = broadcast(0.0);
  }
  int c = 0;
  for (; c + 1 < NC; c += 2) {
    const Packet s0 = broadcast(x[c]), s1 = broadcast(x[c + 1]);
    for (int p = 0; p < P; ++p) {
      acc0[p] = fma(load(a + c * LD + (P0 + p) * kPs), s0, acc0[p]);
      acc1[p] = fma(load(a + (c + 1) * LD + (P0 + p) * kPs), s1, acc1[p]);
    }
  }
  if (c < NC) {
    const Packet s0 = broadcast(x[c]);
    for (int p = 0; p < P; ++p) acc0[p] = fma(load(a + c * LD + (P0 + p) * kPs), s0, acc0[p]);
  }
  for (int p = 0; p < P; ++p) store(y + (P0 + p) * kPs, Eigen::internal::padd(acc0[p], acc1[p]));
}

/// mt(:, j) = Σ_{i=j}^{N−1} bat(:, i) L(i, j) for j < N (mt = bat · L, L lower triangular with
/// leading dimension LDL); bat and mt have leading dimension LD. Blocks of 4 columns.
template <int LD, int LDL, int N>
inline void trmm_lower(const double* bat, const double* l, double* mt) {
  constexpr int P = LD / kPs;
  for (int j0 = 0; j0 < N; j0 += 4) {
    Packet acc[4][P];
    for (int c = 0; c < 4; ++c)
      for (int p = 0; p < P; ++p) acc[c][p] = broadcast(0.0);
    for (int i = j0; i < N; ++i) {
      Packet b[P];
      for (int p = 0; p < P; ++p) b[p] = load(bat + i * LD + p * kPs);
      for (int c = 0; c < 4; ++c) {
        const int j = j0 + c;
        if (j < N && i >= j) {
          const Packet s = broadcast(l[i + j * LDL]);
          for (int p = 0; p < P; ++p) acc[c][p] = fma(b[p], s, acc[c][p]);
        }
      }
    }
    for (int c = 0; c < 4; ++c)
      if (j0 + c < N)
        for (int p = 0; p < P; ++p) store(mt + (j0 + c) * LD + p * kPs, acc[c][p]);
  }
}

/// w(:, j) = h(:, j) + Σ_{l<N} mt(:, l) mt(j, l) for the C columns from j0, rows from packet
/// P0 on (the lower part of w = h + mt mtᵀ; rows above the diagonal are scratch).
template <int LD, int N, int P0, int C>
inline void outer_block(const double* h, const double* mt, double* w, int j0) {
  constexpr int P = LD / kPs - P0;
  Packet acc[C][P];
  for (int c = 0; c < C; ++c)
    for (int p = 0; p < P; ++p) acc[c][p] = load(h + (j0 + c) * LD + (P0 + p) * kPs);
  for (int l = 0; l < N; ++l) {
    Packet m[P];
    for (int p = 0; p < P; ++p) m[p] = load(mt + l * LD + (P0 + p) * kPs);
    for (int c = 0; c < C; ++c) {
      const Packet s = broadcast(mt[j0 + c + l * LD]);
      for (int p = 0; p < P; ++p) acc[c][p] = fma(m[p], s, acc[c][p]);
    }
  }
  for (int c = 0; c < C; ++c)
    for (int p = 0; p < P; ++p) store(w + (j0 + c) * LD + (P0 + p) * kPs, acc[c][p]);
}

template <int LD, int N, int C, int P0 = 0>
inline void outer_block_dispatch(const double* h, const double* mt, double* w, int j0) {
  if constexpr (P0 + 1 < LD / kPs) {
    if (j0 / kPs > P0) return outer_block_dispatch<LD, N, C, P0 + 1>(h, mt, w, j0);
  }
  outer_block<LD, N, P0, C>(h, mt, w, j0);
}

/// Columns [begin, end) of w = h + mt mtᵀ (lower part). begin must be a multiple of 4.
template <int LD, int N>
inline void add_outer(const double* h, const double* mt, double* w, int begin, int end) {
  int j = begin;
  for (; j + 4 <= end; j += 4) outer_block_dispatch<LD, N, 4>(h, mt, w, j);
  for (; j < end; ++j) outer_block_dispatch<LD, N, 1>(h, mt, w, j);
}

/// Column j of the left-looking factorization in LDLᵀ order: w(:, j) ← U(:, j) = W(:, j) −
/// Σ_{l<j} U(:, l) U(j, l) / d_l (rows from packet P0 = j / ps), inv_d[j] = 1 / d_j with
/// d_j = U(j, j). Only one division per column lies on the dependency chain: the term of the
/// newest column l = j − 1 is applied last, and its pivot is read from a scalar.
template <int LD, int P0>
inline bool ldl_column(double* w, double* inv_d, int begin, int j, bool input, double rel_tol) {
  constexpr int P = LD / kPs - P0;
  double* cj = w + j * LD + P0 * kPs;
  const int row = j - P0 * kPs;  // row j inside the first packet
  const double original = cj[row];
  Packet a0[P], a1[P];
  for (int p = 0; p < P; ++p) {
    a0[p] = load(cj + p * kPs);
    a1[p] = broadcast(0.0);
  }
  const int last = j - 1;
  int l = begin;
  for (; l + 1 < last; l += 2) {
    const Packet s0 = broadcast(-w[j + l * LD] * inv_d[l]);
    const Packet s1 = broadcast(-w[j + (l + 1) * LD] * inv_d[l + 1]);
    const double* c0 = w + l * LD + P0 * kPs;
    const double* c1 = c0 + LD;
    for (int p = 0; p < P; ++p) {
      a0[p] = fma(load(c0 + p * kPs), s0, a0[p]);
      a1[p] = fma(load(c1 + p * kPs), s1, a1[p]);
    }
  }
  if (l < last) {
    const Packet s0 = broadcast(-w[j + l * LD] * inv_d[l]);
    const double* c0 = w + l * LD + P0 * kPs;
    for (int p = 0; p < P; ++p) a0[p] = fma(load(c0 + p * kPs), s0, a0[p]);
  }
  for (int p = 0; p < P; ++p) a0[p] = Eigen::internal::padd(a0[p], a1[p]);
  alignas(64) double head[kPs];
  store(head, a0[0]);
  double d = head[row];
  if (last >= begin) {
    const double u = w[j + last * LD];
    const double m = u * inv_d[last];
    d -= u * m;
    const Packet sm = broadcast(-m);
    const double* c0 = w + last * LD + P0 * kPs;
    for (int p = 0; p < P; ++p) a0[p] = fma(load(c0 + p * kPs), sm, a0[p]);
  }
  for (int p = 0; p < P; ++p) store(cj + p * kPs, a0[p]);
  constexpr double kHuge = 1e300;  // also rejects +inf and NaN (comparisons fail)
  if (d > 0.0 && (input || d > rel_tol * std::abs(original)) && d < kHuge) {
    inv_d[j] = 1.0 / d;
    return true;
  }
  if (input || !(d > -1e3 * std::abs(original) - 1.0)) return false;
  inv_d[j] = 0.0;  // semidefinite direction: the column drops out (scaled by 0 below)
  return true;
}

template <int LD, int P0 = 0>
inline bool ldl_column_dispatch(double* w, double* inv_d, int begin, int j, bool input,
                                double rel_tol) {
  if constexpr (P0 + 1 < LD / kPs) {
    if (j / kPs > P0) return ldl_column_dispatch<LD, P0 + 1>(w, inv_d, begin, j, input, rel_tol);
  }
  return ldl_column<LD, P0>(w, inv_d, begin, j, input, rel_tol);
}

template <int LD, int P0 = 0>
inline void scale_column_dispatch(double* w, int j, double s) {
  if constexpr (P0 + 1 < LD / kPs) {
    if (j / kPs > P0) return scale_column_dispatch<LD, P0 + 1>(w, j, s);
  }
  const Packet ps = broadcast(s);
  for (int p = P0; p < LD / kPs; ++p)
    store(w + j * LD + p * kPs, Eigen::internal::pmul(load(w + j * LD + p * kPs), ps));
}

/// Left-looking Cholesky of columns [begin, end) in place (lower), with the pivot rules of
/// detail::cholesky_lower; inv_diag[j] = 1 / L(j, j) (0 for a zeroed state column). Computed
/// as U = L·diag(√d) with the divisions only, then scaled by one vectorised square root.
template <int LD>
inline bool cholesky(double* w, double* inv_diag, int begin, int end, int definite_end,
                     double rel_tol) {
  for (int j = begin; j < end; ++j)
    if (!ldl_column_dispatch<LD>(w, inv_diag, begin, j, j < definite_end, rel_tol)) return false;
  for (int p = 0; p < LD / kPs; ++p)  // inv_diag ← √(1/d) = 1 / L(j, j)
    store(inv_diag + p * kPs, Eigen::internal::psqrt(load(inv_diag + p * kPs)));
  for (int j = begin; j < end; ++j) scale_column_dispatch<LD>(w, j, inv_diag[j]);
  return true;
}

/// x ← L⁻¹ x, L the leading N × N lower triangle of w (leading dimension LD). Fully unrolled on
/// a local copy, so that x stays in registers.
template <int LD, int N>
[[gnu::flatten]] inline void solve_lower(const double* w, const double* inv_diag, double* x) {
  double v[N];
  unroll<N>([&](auto i) { v[i] = x[i]; });
  unroll<N>([&](auto j) {
    v[j] *= inv_diag[j];
    unroll<N>([&](auto i) {
      if constexpr (i > j) v[i] -= w[i + j * LD] * v[j];
    });
  });
  unroll<N>([&](auto i) { x[i] = v[i]; });
}

/// x ← L⁻ᵀ x, L the leading N × N lower triangle of w (leading dimension LD).
template <int LD, int N>
[[gnu::flatten]] inline void solve_lower_transpose(const double* w, const double* inv_diag,
                                                   double* x) {
  double v[N];
  unroll<N>([&](auto i) { v[i] = x[i]; });
  unroll<N>([&](auto jr) {
    constexpr int j = N - 1 - decltype(jr)::value;
    v[j] *= inv_diag[j];
    unroll<N>([&](auto i) {
      if constexpr (i < j) v[i] -= w[j + i * LD] * v[j];
    });
  });
  unroll<N>([&](auto i) { x[i] = v[i]; });
}

/// Feedback gains of one stage from its factor w = [Lu 0; Lxu L] (leading dimension LD, NU
/// inputs, NX states, inv_diag = 1 / diag): Kᵀ = −Lxu Lu⁻¹ (NX × NU, leading dimension LDKT)
/// by a triangular solve with NX right-hand sides vectorised over the rows, and
/// K = −R̃⁻¹S̃ = −Lu⁻ᵀLxuᵀ (NU × NX) as its transpose.
template <int LD, int NU, int NX, int LDKT>
inline void feedback_gains(const double* w, const double* inv_diag, double* k, double* kt) {
  static_assert(LDKT % kPs == 0 && NU % kPs == 0, "padded sizes");
  constexpr int PT = LDKT / kPs;
  // Kᵀ Lu = −Lxu, solved column by column from the right.
  for (int j = NU - 1; j >= 0; --j) {
    Packet acc[PT];
    for (int p = 0; p < PT; ++p) acc[p] = Eigen::internal::pnegate(load(w + j * LD + NU + p * kPs));
    for (int l = j + 1; l < NU; ++l) {
      const Packet s = broadcast(-w[l + j * LD]);
      for (int p = 0; p < PT; ++p) acc[p] = fma(load(kt + l * LDKT + p * kPs), s, acc[p]);
    }
    const Packet s = broadcast(inv_diag[j]);
    for (int p = 0; p < PT; ++p) store(kt + j * LDKT + p * kPs, Eigen::internal::pmul(acc[p], s));
  }
  for (int i = 0; i < NX; ++i)
    for (int c = 0; c < NU; ++c) k[c + i * NU] = kt[i + c * LDKT];
}

}  // namespace cablecue::qp::detail::fixed
