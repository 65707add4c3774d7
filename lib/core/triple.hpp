// A 3-vector of plain members with the part of Eigen's interface the physics kernels use (dot, cross, norms,
// arithmetic). GCC's loop vectoriser spreads a loop over such values across SIMD lanes, one iteration per lane;
// it gives up on loops over Eigen's fixed-size vectors (GCC 12). Used by the DEM's batched contact loop.
#pragma once
#include <cmath>

// Forces inlining of the small functions a vectorised loop calls: GCC's unit-growth limit can otherwise leave a
// call in the loop, and a loop with a call does not vectorise.
#if defined(__GNUC__)
#define LPBF_INLINE [[gnu::always_inline]] inline
#else
#define LPBF_INLINE inline
#endif

namespace lpbf {

template <class T>
struct Triple {
  using Scalar = T;
  T v[3];

  Triple() = default;
  Triple(T x, T y, T z) : v{x, y, z} {}
  static Triple Zero() { return {T(0), T(0), T(0)}; }

  T& operator[](int c) { return v[c]; }
  T operator[](int c) const { return v[c]; }
  T x() const { return v[0]; }
  T y() const { return v[1]; }
  T z() const { return v[2]; }

  T dot(const Triple& o) const { return v[0] * o.v[0] + v[1] * o.v[1] + v[2] * o.v[2]; }
  T squaredNorm() const { return dot(*this); }
  T norm() const { return std::sqrt(squaredNorm()); }
  Triple cross(const Triple& o) const {
    return {v[1] * o.v[2] - v[2] * o.v[1], v[2] * o.v[0] - v[0] * o.v[2], v[0] * o.v[1] - v[1] * o.v[0]};
  }

  Triple& operator+=(const Triple& o) {
    for (int c = 0; c < 3; ++c) v[c] += o.v[c];
    return *this;
  }
  Triple& operator-=(const Triple& o) {
    for (int c = 0; c < 3; ++c) v[c] -= o.v[c];
    return *this;
  }
  Triple& operator*=(T s) {
    for (int c = 0; c < 3; ++c) v[c] *= s;
    return *this;
  }
  friend Triple operator+(Triple a, const Triple& b) { return a += b; }
  friend Triple operator-(Triple a, const Triple& b) { return a -= b; }
  friend Triple operator-(const Triple& a) { return {-a.v[0], -a.v[1], -a.v[2]}; }
  friend Triple operator*(T s, Triple a) { return a *= s; }
  friend Triple operator*(Triple a, T s) { return a *= s; }
};

}  // namespace lpbf
