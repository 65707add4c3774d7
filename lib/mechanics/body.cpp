// Bonded-particle body: springs, volumetric term, equilibrium (see body.hpp for the model and its sources).
#include "mechanics/body.hpp"

#include <Eigen/Dense>
#include <Eigen/IterativeLinearSolvers>  // the incomplete-Cholesky and Jacobi fallbacks
#include <Eigen/Sparse>
#ifdef LPBF_HAVE_CHOLMOD
#include <cholmod.h>
#include <sys/mman.h>
#endif
#include <algorithm>
#include <cstring>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <memory>
#include <cmath>
#include <numeric>
#include <string>
#include <unordered_set>

#include "core/error.hpp"
#include "core/interrupt.hpp"

namespace lpbf::mechanics {
namespace {

std::uint64_t key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | b;
}

// Least-squares gradient weights g_k = B⁻¹ x_k, B = Σ x_k x_kᵀ; false when B spans fewer than three dimensions.
bool gradient_weights(const std::vector<Vec3>& branch, std::vector<Vec3>& g) {
  Eigen::Matrix3d B = Eigen::Matrix3d::Zero();
  for (const auto& x : branch) B += x * x.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(B);
  const auto ev = eig.eigenvalues();
  if (!(ev(0) > 1e-3 * ev(2))) return false;  // nearly planar or collinear neighbourhood
  const Eigen::Matrix3d inv = B.inverse();
  g.clear();
  for (const auto& x : branch) g.push_back(inv * x);
  return true;
}

}  // namespace

std::vector<std::uint8_t> held_particles(std::size_t n, const std::vector<std::array<std::uint32_t, 2>>& bonds) {
  std::vector<std::uint8_t> alive(n, 1);
  std::vector<std::vector<std::uint32_t>> adj(n);
  for (const auto& b : bonds) {
    adj[b[0]].push_back(b[1]);
    adj[b[1]].push_back(b[0]);
  }
  std::vector<std::uint32_t> reach;
  for (bool changed = true; changed;) {
    changed = false;
    for (std::uint32_t i = 0; i < n; ++i) {
      if (!alive[i]) continue;
      reach.clear();
      for (auto j : adj[i]) {
        if (!alive[j]) continue;
        reach.push_back(j);
        for (auto k : adj[j])
          if (alive[k] && k != i) reach.push_back(k);
      }
      std::sort(reach.begin(), reach.end());
      if (std::unique(reach.begin(), reach.end()) - reach.begin() < 3) {
        alive[i] = 0;
        changed = true;
      }
    }
  }
  return alive;
}

std::vector<std::int32_t> pieces(std::size_t n, const std::vector<std::array<std::uint32_t, 2>>& bonds,
                                 const std::vector<std::uint8_t>& alive, std::vector<std::size_t>* sizes) {
  std::vector<std::vector<std::uint32_t>> adj(n);
  for (const auto& b : bonds)
    if (alive[b[0]] && alive[b[1]]) {
      adj[b[0]].push_back(b[1]);
      adj[b[1]].push_back(b[0]);
    }
  std::vector<std::int32_t> piece(n, -1);
  if (sizes) sizes->clear();
  std::int32_t count = 0;
  for (std::size_t s = 0; s < n; ++s) {
    if (!alive[s] || piece[s] >= 0) continue;
    std::vector<std::uint32_t> stack{static_cast<std::uint32_t>(s)};
    piece[s] = count;
    std::size_t size = 0;
    while (!stack.empty()) {
      const auto i = stack.back();
      stack.pop_back();
      ++size;
      for (auto j : adj[i])
        if (piece[j] < 0) {
          piece[j] = count;
          stack.push_back(j);
        }
    }
    if (sizes) sizes->push_back(size);
    ++count;
  }
  return piece;
}

double scale_lattice_to_modulus(Body& body, const std::vector<std::uint8_t>& lat, double E) {
  const std::size_t n = body.size();
  std::vector<int> springs(n, 0), lattice_springs(n, 0);
  for (const auto& sp : body.springs) {
    ++springs[sp.i];
    ++springs[sp.j];
    if (lat[sp.i] && lat[sp.j]) {
      ++lattice_springs[sp.i];
      ++lattice_springs[sp.j];
    }
  }
  int full = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (lat[i]) full = std::max(full, lattice_springs[i]);
  std::vector<std::uint8_t> interior(n, 0);
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (lat[i] && full > 0 && lattice_springs[i] == full && springs[i] == full) {
      interior[i] = 1;
      ++count;
    }
  if (count == 0) return 1.0;
  for (auto& sp : body.springs)
    if (lat[sp.i] && lat[sp.j]) sp.stiffness /= fabric_weight(body.fabric_factor, sp.n);
  // Σ over the interior particles of their springs' (1/2) k ℓ² m mᵀ (m: n in Voigt order), and their volumes.
  Eigen::Matrix<double, 6, 6> Cs = Eigen::Matrix<double, 6, 6>::Zero();
  double V = 0.0;
  for (std::size_t i = 0; i < n; ++i)
    if (interior[i]) V += body.volume[i];
  for (const auto& sp : body.springs) {
    const int ends = interior[sp.i] + interior[sp.j];
    if (ends == 0) continue;
    const Vec3& v = sp.n;
    Eigen::Matrix<double, 6, 1> m;
    m << v.x() * v.x(), v.y() * v.y(), v.z() * v.z(), v.y() * v.z(), v.x() * v.z(), v.x() * v.y();
    Cs += 0.5 * ends * sp.stiffness * sp.length * sp.length * m * m.transpose();
  }
  Cs /= V;
  Eigen::Matrix<double, 6, 6> Cv = Eigen::Matrix<double, 6, 6>::Zero();
  Cv.topLeftCorner<3, 3>().setConstant(body.volumetric_modulus);
  auto modulus = [&](double f) {
    const Eigen::Matrix<double, 6, 6> S = (f * Cs + Cv).inverse();
    return 1.0 / S(2, 2);
  };
  double lo = 1e-3, hi = 1e3;
  for (int it = 0; it < 100; ++it) {
    const double mid = std::sqrt(lo * hi);
    (modulus(mid) < E ? lo : hi) = mid;
  }
  const double f = std::sqrt(lo * hi);
  for (auto& sp : body.springs)
    if (lat[sp.i] && lat[sp.j]) sp.stiffness *= f;
  return f;
}

void State::reset(const Body& body) {
  u.assign(body.size(), Vec3::Zero());
  spring_offset.assign(body.springs.size(), 0.0);
  spring_plastic.assign(body.springs.size(), 0.0);
  volumetric_offset.assign(body.size(), 0.0);
}

void set_parameters(Body& body, const ModelParameters& mp) {
  const std::size_t n = body.size();
  std::vector<double> s2(n, 0.0);
  for (const auto& s : body.springs) {
    s2[s.i] += s.length * s.length;
    s2[s.j] += s.length * s.length;
  }
  for (auto& s : body.springs)
    s.stiffness = mp.spring_factor * fabric_weight(mp.fabric_factor, s.n) * 6.0 * mp.youngs_modulus *
                  (body.volume[s.i] / s2[s.i] + body.volume[s.j] / s2[s.j]);
  body.fabric_factor = mp.fabric_factor;
  body.volumetric_modulus = mp.volumetric_ratio * mp.youngs_modulus;
  body.youngs_modulus = mp.youngs_modulus;
  body.yield_factor = mp.yield_factor;
}

Body build_body(const std::vector<Vec3>& position, const std::vector<double>& volume, const PeriodicBox& box,
                const std::vector<std::array<std::uint32_t, 2>>& bonds, const ModelParameters& mp) {
  const std::size_t n = position.size();
  if (volume.size() != n) throw Error("mechanics: one cell volume per particle needed");
  Body body;
  body.volume = volume;
  // Bond graph adjacency (deduplicated, no self bonds).
  std::vector<std::vector<std::uint32_t>> adj(n);
  std::unordered_set<std::uint64_t> seen;
  for (const auto& b : bonds) {
    if (b[0] == b[1] || b[0] >= n || b[1] >= n) throw Error("mechanics: bond names a particle outside the body");
    if (!seen.insert(key(b[0], b[1])).second) continue;
    adj[b[0]].push_back(b[1]);
    adj[b[1]].push_back(b[0]);
  }
  for (auto& a : adj) std::sort(a.begin(), a.end());
  auto branch = [&](std::uint32_t i, std::uint32_t j) { return box.minimum_image(position[i], position[j]); };
  auto add_spring = [&](std::uint32_t i, std::uint32_t j, bool is_bond) {
    const Vec3 x = branch(i, j);
    const double len = x.norm();
    if (!(len > 0.0)) throw Error("mechanics: two bonded particles sit at the same place");
    body.springs.push_back({i, j, x / len, len, 0.0, is_bond});
  };
  // Bonds first, then the second neighbours (i < k through a common neighbour j), each pair once.
  std::unordered_set<std::uint64_t> springs;
  for (std::uint32_t i = 0; i < n; ++i)
    for (auto j : adj[i])
      if (i < j) {
        springs.insert(key(i, j));
        add_spring(i, j, true);
      }
  for (std::uint32_t j = 0; j < n; ++j)
    for (std::size_t a = 0; a < adj[j].size(); ++a)
      for (std::size_t b = a + 1; b < adj[j].size(); ++b) {
        const std::uint32_t i = adj[j][a], k = adj[j][b];
        if (springs.insert(key(i, k)).second) add_spring(std::min(i, k), std::max(i, k), false);
      }
  // Volumetric operator over the bonds; over the two-bond neighbourhood where the bonds are not enough.
  body.vol_start.assign(n + 1, 0);
  std::vector<std::vector<std::uint32_t>> hood(n);
  std::vector<Vec3> xs, g;
  for (std::uint32_t i = 0; i < n; ++i) {
    std::vector<std::uint32_t> nb = adj[i];
    xs.clear();
    for (auto j : nb) xs.push_back(branch(i, j));
    bool ok = nb.size() >= 3 && gradient_weights(xs, g);
    if (!ok) {
      std::unordered_set<std::uint32_t> wide(nb.begin(), nb.end());
      for (auto j : adj[i])
        for (auto k : adj[j])
          if (k != i) wide.insert(k);
      nb.assign(wide.begin(), wide.end());
      std::sort(nb.begin(), nb.end());
      xs.clear();
      for (auto j : nb) xs.push_back(branch(i, j));
      ok = nb.size() >= 3 && gradient_weights(xs, g);
    }
    if (ok) {
      body.vol_nb.insert(body.vol_nb.end(), nb.begin(), nb.end());
      body.vol_g.insert(body.vol_g.end(), g.begin(), g.end());
    }
    body.vol_start[i + 1] = static_cast<std::uint32_t>(body.vol_nb.size());
  }
  set_parameters(body, mp);
  return body;
}

double spring_elongation(const Body& body, const State& st, const std::vector<double>& eth, std::size_t s) {
  const Spring& sp = body.springs[s];
  return (st.u[sp.j] - st.u[sp.i]).dot(sp.n) - sp.length * 0.5 * (eth[sp.i] + eth[sp.j]) - st.spring_offset[s] -
         st.spring_plastic[s];
}

double volumetric_strain(const Body& body, const State& st, const std::vector<double>& eth, std::size_t i) {
  double e = 0.0;
  for (auto k = body.vol_start[i]; k < body.vol_start[i + 1]; ++k) e += body.vol_g[k].dot(st.u[body.vol_nb[k]] - st.u[i]);
  return e - 3.0 * eth[i] - st.volumetric_offset[i];
}

std::vector<double> yield_elongations(const Body& body, const Load& load, const SolveOptions& o) {
  std::vector<double> ey(body.springs.size(), std::numeric_limits<double>::infinity());
  if (o.yield_stress)
    for (std::size_t s = 0; s < body.springs.size(); ++s) {
      const Spring& sp = body.springs[s];
      const double T = 0.5 * (load.temperature[sp.i] + load.temperature[sp.j]);
      ey[s] = body.yield_factor * o.yield_stress(T) / body.youngs_modulus * sp.length;
    }
  return ey;
}

namespace {

// Return mapping of one spring: the elastic elongation after yielding at ±e_y, and the plastic increment.
struct Mapped {
  double e, dp;
  bool yielded;
};
Mapped return_map(double e_trial, double ey) {
  if (std::abs(e_trial) <= ey) return {e_trial, 0.0, false};
  const double e = std::copysign(ey, e_trial);
  return {e, e_trial - e, true};
}

double internal_forces_at(const Body& body, const State& st, const Load& load, const std::vector<double>& ey,
                          std::vector<Vec3>& F, std::vector<double>* plastic_trial, std::vector<std::uint8_t>* yielded,
                          std::size_t* yielding) {
  const std::size_t n = body.size();
  F.assign(n, Vec3::Zero());
  double scale = 0.0;
  if (yielding) *yielding = 0;
  for (std::size_t s = 0; s < body.springs.size(); ++s) {
    const Spring& sp = body.springs[s];
    const auto m = return_map(spring_elongation(body, st, load.thermal_strain, s), ey[s]);
    if (plastic_trial) (*plastic_trial)[s] = st.spring_plastic[s] + m.dp;
    if (yielded) (*yielded)[s] = m.yielded;
    if (yielding) *yielding += m.yielded;
    const double f = sp.stiffness * m.e;
    F[sp.i] += f * sp.n;
    F[sp.j] -= f * sp.n;
    scale += 2.0 * f * f;
  }
  const double K = body.volumetric_modulus;
  if (K > 0.0)
    for (std::uint32_t i = 0; i < n; ++i) {
      if (body.vol_start[i] == body.vol_start[i + 1]) continue;
      const double c = K * body.volume[i] * volumetric_strain(body, st, load.thermal_strain, i);
      Vec3 sum = Vec3::Zero();
      for (auto k = body.vol_start[i]; k < body.vol_start[i + 1]; ++k) {
        F[body.vol_nb[k]] -= c * body.vol_g[k];
        sum += body.vol_g[k];
      }
      F[i] += c * sum;
      scale += c * c * sum.squaredNorm();
    }
  return std::sqrt(scale);
}

}  // namespace

double internal_forces(const Body& body, const State& st, const Load& load, const SolveOptions& o, std::vector<Vec3>& F,
                       std::vector<double>* plastic_trial, std::vector<std::uint8_t>* yielded, std::size_t* yielding) {
  return internal_forces_at(body, st, load, yield_elongations(body, load, o), F, plastic_trial, yielded, yielding);
}

double incremental_energy(const Body& body, const State& st, const Load& load, const SolveOptions& o) {
  const auto ey = yield_elongations(body, load, o);
  double w = 0.0;
  for (std::size_t s = 0; s < body.springs.size(); ++s) {
    const Spring& sp = body.springs[s];
    const double et = spring_elongation(body, st, load.thermal_strain, s);
    const auto m = return_map(et, ey[s]);
    // Past yield the energy grows linearly: k e_y |e_t| − ½ k e_y² (equal value and slope at |e_t| = e_y).
    w += m.yielded ? sp.stiffness * (std::abs(m.e) * std::abs(et) - 0.5 * m.e * m.e) : 0.5 * sp.stiffness * et * et;
  }
  const double K = body.volumetric_modulus;
  if (K > 0.0)
    for (std::size_t i = 0; i < body.size(); ++i) {
      if (body.vol_start[i] == body.vol_start[i + 1]) continue;
      const double v = volumetric_strain(body, st, load.thermal_strain, i);
      w += 0.5 * K * body.volume[i] * v * v;
    }
  return w;
}

namespace {

#ifdef LPBF_HAVE_CHOLMOD
// CHOLMOD's large blocks (the factor and its workspaces: 0.5 GB on the print's 57,000-particle body) asked of the
// kernel as transparent huge pages (madvise; a no-op where THP is off): first touching a fresh factor otherwise
// takes a page fault every 4 KiB, a sixth of the print's release stage (docs/validation/stress.md).
void advise_huge_pages(void* p, std::size_t n) {
  constexpr std::uintptr_t huge = std::uintptr_t{2} << 20;
  if (!p || n < 4 * huge) return;
  const auto a = (reinterpret_cast<std::uintptr_t>(p) + huge - 1) & ~(huge - 1);
  const auto e = (reinterpret_cast<std::uintptr_t>(p) + n) & ~(huge - 1);
  if (e > a) madvise(reinterpret_cast<void*>(a), e - a, MADV_HUGEPAGE);
}
void* huge_malloc(std::size_t n) {
  void* p = std::malloc(n);
  advise_huge_pages(p, n);
  return p;
}
void* huge_calloc(std::size_t count, std::size_t size) {
  void* p = std::calloc(count, size);
  advise_huge_pages(p, count * size);
  return p;
}
void* huge_realloc(void* old, std::size_t n) {
  void* p = std::realloc(old, n);
  advise_huge_pages(p, n);
  return p;
}
void use_huge_pages_for_cholmod() {
  SuiteSparse_config.malloc_func = huge_malloc;
  SuiteSparse_config.calloc_func = huge_calloc;
  SuiteSparse_config.realloc_func = huge_realloc;
  SuiteSparse_config.free_func = std::free;
}

// The supernodal Cholesky factor of a lower-triangle stiffness (CHOLMOD, Chen, Davis, Hager & Rajamanickam 2008),
// ordered by METIS nested dissection of the particle graph with each particle's degrees of freedom kept together:
// the fill of the degree-of-freedom ordering at a third of its graph (on the print's 56,000-particle body: 52 M
// entries either way; the ordering 3x faster). `owner`: the particle of each degree of freedom.
class CholmodFactor {
 public:
  CholmodFactor(const Eigen::SparseMatrix<double>& K, const std::vector<int>& owner) {
    static const bool hooked = (use_huge_pages_for_cholmod(), true);  // once, before CHOLMOD's first allocation
    (void)hooked;
    cholmod_start(&c_);
    const int n = static_cast<int>(K.rows());
    cholmod_sparse A = view(K);
    // The particle graph: particles renumbered 0..np-1 in order of their first degree of freedom.
    std::vector<int> node(n), first;
    for (int d = 0; d < n; ++d) {
      if (d == 0 || owner[d] != owner[d - 1]) first.push_back(d);
      node[d] = static_cast<int>(first.size()) - 1;
    }
    const int np = static_cast<int>(first.size());
    first.push_back(n);
    std::vector<int> gp{0}, gi;  // lower-triangle pattern of the particle graph, by column
    for (int q = 0; q < np; ++q) {
      const std::size_t col_start = gi.size();
      for (int d = first[q]; d < first[q + 1]; ++d)
        for (int k = K.outerIndexPtr()[d]; k < K.outerIndexPtr()[d + 1]; ++k) gi.push_back(node[K.innerIndexPtr()[k]]);
      std::sort(gi.begin() + static_cast<std::ptrdiff_t>(col_start), gi.end());
      gi.erase(std::unique(gi.begin() + static_cast<std::ptrdiff_t>(col_start), gi.end()), gi.end());
      gp.push_back(static_cast<int>(gi.size()));
    }
    cholmod_sparse G{};
    G.nrow = G.ncol = static_cast<std::size_t>(np);
    G.nzmax = gi.size();
    G.p = gp.data();
    G.i = gi.data();
    G.stype = -1;
    G.itype = CHOLMOD_INT;
    G.xtype = CHOLMOD_PATTERN;
    G.dtype = CHOLMOD_DOUBLE;
    G.sorted = 1;
    G.packed = 1;
    std::vector<int> particle_order(static_cast<std::size_t>(np)), perm;
    perm.reserve(static_cast<std::size_t>(n));
    if (!cholmod_metis(&G, nullptr, 0, 1, particle_order.data(), &c_)) return;
    for (int q : particle_order)
      for (int d = first[q]; d < first[q + 1]; ++d) perm.push_back(d);
    c_.nmethods = 1;
    c_.method[0].ordering = CHOLMOD_GIVEN;
    c_.postorder = 1;
    c_.supernodal = CHOLMOD_SUPERNODAL;
    L_ = cholmod_analyze_p(&A, perm.data(), nullptr, 0, &c_);
    if (!L_) return;
    ok_ = cholmod_factorize(&A, L_, &c_) && c_.status == CHOLMOD_OK && L_->minor == L_->n;
  }
  ~CholmodFactor() {
    if (L_) cholmod_free_factor(&L_, &c_);
    cholmod_finish(&c_);
  }
  CholmodFactor(const CholmodFactor&) = delete;
  CholmodFactor& operator=(const CholmodFactor&) = delete;
  bool ok() const { return ok_; }
  Eigen::VectorXd solve(const Eigen::VectorXd& r) const {
    cholmod_dense b{};
    b.nrow = static_cast<std::size_t>(r.size());
    b.ncol = 1;
    b.nzmax = b.d = b.nrow;
    b.x = const_cast<double*>(r.data());
    b.xtype = CHOLMOD_REAL;
    b.dtype = CHOLMOD_DOUBLE;
    cholmod_dense* x = cholmod_solve(CHOLMOD_A, L_, &b, &c_);
    if (!x) throw Error("mechanics: the Cholesky solve failed (CHOLMOD status " + std::to_string(c_.status) + ")");
    Eigen::VectorXd out = Eigen::Map<const Eigen::VectorXd>(static_cast<const double*>(x->x), r.size());
    cholmod_free_dense(&x, &c_);
    return out;
  }

 private:
  static cholmod_sparse view(const Eigen::SparseMatrix<double>& K) {
    cholmod_sparse A{};
    A.nrow = A.ncol = static_cast<std::size_t>(K.rows());
    A.nzmax = static_cast<std::size_t>(K.nonZeros());
    A.p = const_cast<int*>(K.outerIndexPtr());
    A.i = const_cast<int*>(K.innerIndexPtr());
    A.x = const_cast<double*>(K.valuePtr());
    A.stype = -1;  // lower triangle
    A.itype = CHOLMOD_INT;
    A.xtype = CHOLMOD_REAL;
    A.dtype = CHOLMOD_DOUBLE;
    A.sorted = 1;
    A.packed = 1;
    return A;
  }
  mutable cholmod_common c_{};
  cholmod_factor* L_ = nullptr;
  bool ok_ = false;
};
#endif

// The preconditioner: a complete (supernodal, CHOLMOD) Cholesky factorisation of the elastic stiffness where
// available, else incomplete Cholesky, else Jacobi. Factorised once per body and supports (Equilibrium): the
// plastic stiffness differs only in the springs that yield, so the elastic factor stays a close approximation of it.
// `owner`: the particle of each degree of freedom (the ordering keeps a particle's together).
class Preconditioner {
 public:
  Preconditioner(const Eigen::SparseMatrix<double>& K, const std::vector<int>& owner) {
#ifdef LPBF_HAVE_CHOLMOD
    cholmod_ = std::make_unique<CholmodFactor>(K, owner);
    if (cholmod_->ok()) return;
    cholmod_.reset();
#endif
    ic_ = std::make_unique<IC>();
    ic_->compute(K);
    if (ic_->info() == Eigen::Success) return;
    ic_.reset();  // incomplete Cholesky broke down: Jacobi
    jacobi_ = std::make_unique<Eigen::DiagonalPreconditioner<double>>();
    jacobi_->compute(K);
  }
  std::string name() const {
#ifdef LPBF_HAVE_CHOLMOD
    if (cholmod_) return "cholmod";
#endif
    return ic_ ? "incomplete-cholesky" : "jacobi";
  }
  Eigen::VectorXd apply(const Eigen::VectorXd& r) const {
#ifdef LPBF_HAVE_CHOLMOD
    if (cholmod_) return cholmod_->solve(r);
#endif
    if (ic_) return ic_->solve(r);
    return jacobi_->solve(r);
  }

 private:
  using IC = Eigen::IncompleteCholesky<double, Eigen::Lower, Eigen::AMDOrdering<int>>;
#ifdef LPBF_HAVE_CHOLMOD
  std::unique_ptr<CholmodFactor> cholmod_;
#endif
  std::unique_ptr<IC> ic_;
  std::unique_ptr<Eigen::DiagonalPreconditioner<double>> jacobi_;
};

}  // namespace

// The elastic stiffness on the free degrees of freedom, lower triangle: assembled by 3×3 blocks on the particle
// graph (springs, and the pairs within one particle's volumetric neighbourhood), then written column by column.
Eigen::SparseMatrix<double> elastic_stiffness(const Body& body, const std::vector<int>& dof, int nfree) {
  const std::size_t n = body.size();
  auto star_size = [&](std::uint32_t i) { return body.vol_start[i + 1] - body.vol_start[i]; };
  auto star_node = [&](std::uint32_t i, std::uint32_t k) {  // k = 0..size: the neighbours, then i itself
    return k == star_size(i) ? i : body.vol_nb[body.vol_start[i] + k];
  };
  const bool volumetric = body.volumetric_modulus > 0.0;
  // The block pattern: for each column particle b, the row particles a >= b that share a spring or a star.
  std::vector<std::vector<std::uint32_t>> rows(n);
  for (std::uint32_t b = 0; b < n; ++b) rows[b].push_back(b);
  for (const Spring& sp : body.springs) rows[std::min(sp.i, sp.j)].push_back(std::max(sp.i, sp.j));
  if (volumetric)
    for (std::uint32_t i = 0; i < n; ++i) {
      if (star_size(i) == 0) continue;
      for (std::uint32_t x = 0; x <= star_size(i); ++x)
        for (std::uint32_t y = 0; y <= star_size(i); ++y) {
          const std::uint32_t a = star_node(i, x), b = star_node(i, y);
          if (a > b) rows[b].push_back(a);
        }
    }
  std::vector<std::size_t> start(n + 1, 0);
  for (std::uint32_t b = 0; b < n; ++b) {
    std::sort(rows[b].begin(), rows[b].end());
    rows[b].erase(std::unique(rows[b].begin(), rows[b].end()), rows[b].end());
    start[b + 1] = start[b] + rows[b].size();
  }
  std::vector<Eigen::Matrix3d> block(start[n], Eigen::Matrix3d::Zero());
  auto at = [&](std::uint32_t a, std::uint32_t b) -> Eigen::Matrix3d& {  // block (row a, column b), a >= b
    const auto& r = rows[b];
    return block[start[b] + static_cast<std::size_t>(std::lower_bound(r.begin(), r.end(), a) - r.begin())];
  };
  for (const Spring& sp : body.springs) {
    const Eigen::Matrix3d m = sp.stiffness * sp.n * sp.n.transpose();
    at(sp.i, sp.i) += m;
    at(sp.j, sp.j) += m;
    at(std::max(sp.i, sp.j), std::min(sp.i, sp.j)) -= m;
  }
  if (volumetric)
    for (std::uint32_t i = 0; i < n; ++i) {
      const auto b0 = body.vol_start[i];
      if (star_size(i) == 0) continue;
      const double c = body.volumetric_modulus * body.volume[i];
      Vec3 gi = Vec3::Zero();
      for (auto k = b0; k < body.vol_start[i + 1]; ++k) gi -= body.vol_g[k];
      auto g = [&](std::uint32_t k) -> Vec3 { return k == star_size(i) ? gi : body.vol_g[b0 + k]; };
      for (std::uint32_t x = 0; x <= star_size(i); ++x)
        for (std::uint32_t y = 0; y <= star_size(i); ++y) {
          const std::uint32_t a = star_node(i, x), b = star_node(i, y);
          if (a >= b) at(a, b) += c * g(x) * g(y).transpose();
        }
    }
  // Columns in the order of the degrees of freedom (particle, then axis), rows ascending within each.
  double diagonal_sum = 0.0;
  for (std::uint32_t b = 0; b < n; ++b)
    for (int q = 0; q < 3; ++q)
      if (dof[3 * b + q] >= 0) diagonal_sum += block[start[b]](q, q);
  const double floor = 1e-12 * diagonal_sum / nfree;
  std::vector<int> outer{0}, inner;
  std::vector<double> value;
  for (std::uint32_t b = 0; b < n; ++b)
    for (int q = 0; q < 3; ++q) {
      if (dof[3 * b + q] < 0) continue;
      for (std::size_t k = start[b]; k < start[b + 1]; ++k) {
        const std::uint32_t a = rows[b][k - start[b]];
        for (int p = a == b ? q : 0; p < 3; ++p) {
          const int r = dof[3 * a + p];
          const double v = block[k](p, q) + (a == b && p == q ? floor : 0.0);
          if (r >= 0 && (v != 0.0 || r == dof[3 * b + q])) {
            inner.push_back(r);
            value.push_back(v);
          }
        }
      }
      outer.push_back(static_cast<int>(inner.size()));
    }
  Eigen::SparseMatrix<double> K(nfree, nfree);
  K.resizeNonZeros(static_cast<Eigen::Index>(inner.size()));
  std::copy(outer.begin(), outer.end(), K.outerIndexPtr());
  std::copy(inner.begin(), inner.end(), K.innerIndexPtr());
  std::copy(value.begin(), value.end(), K.valuePtr());
  return K;
}

namespace {

// The incremental energy W(u) (quadratic springs that turn linear past yield, plus the volumetric term) is convex,
// and its gradient is −R(u). It is minimised by preconditioned nonlinear conjugate gradients (Polak–Ribière+,
// Nocedal & Wright 2006, §5.2; restarted on a non-descent direction), each step an exact line search. On an
// elastic body with the exact factor this is one step; with plasticity the elastic factor preconditions the
// iteration, which costs one triangular solve per step. (Newton on a tangent that keeps a yielding spring's
// stiffness, each step an inner CG solve, converged no faster per step and cost about 13 solves each: 4× slower.)
class Minimiser {
 public:
  // `dof`: each particle axis's free degree of freedom (-1: prescribed, by `load.fixed`), `nfree` of them.
  Minimiser(const Body& body, State& st, const Load& load, const SolveOptions& o, const std::vector<int>& dof, int nfree)
      : body_(body), st_(st), load_(load), o_(o), dof_(dof), nfree_(nfree) {
    const std::size_t n = body.size();
    if (st.u.size() != n || st.spring_offset.size() != body.springs.size())
      throw Error("mechanics: the state does not belong to this body");
    if (load.thermal_strain.size() != n || load.fixed.size() != n || load.temperature.size() != n)
      throw Error("mechanics: the load does not belong to this body");
    for (std::size_t i = 0; i < n; ++i)  // prescribed displacements set now
      for (int a = 0; a < 3; ++a)
        if (dof[3 * i + a] < 0) st.u[i][a] = load.prescribed.empty() ? 0.0 : load.prescribed[i][a];
    plastic_trial_.resize(body.springs.size());
    ey_ = yield_elongations(body, load, o);
  }

  // Everything prescribed: the return mapping alone.
  SolveReport commit_prescribed() {
    SolveReport rep;
    std::vector<Vec3> F;
    internal_forces_at(body_, st_, load_, ey_, F, &plastic_trial_, nullptr, &rep.yielding);
    st_.spring_plastic = plastic_trial_;
    rep.converged = true;
    return rep;
  }

  SolveReport run(const Preconditioner& pre) {
    SolveReport rep;
    double scale = residual(rep);
    const double first = R_.norm();
    Eigen::VectorXd z = pre.apply(R_), d = z, R_old;
    double zr = z.dot(R_);
    for (rep.iterations = 0;; ++rep.iterations) {
      const double rn = R_.norm();
      // Relative to the internal forces, or to the load's first out-of-balance force where those vanish (a free
      // body's stress-free expansion).
      const double ref = std::max(scale, 1e-6 * first);
      rep.residual = ref > 0.0 ? rn / ref : rn;
      if (rn <= o_.tolerance * std::max(ref, 1e-300) || rn == 0.0) {
        rep.converged = true;
        break;
      }
      if (rep.iterations == o_.max_iterations) break;
      if (!(rn < 1e6 * std::max(first, 1e-300))) throw Error("mechanics: the equilibrium iteration diverged");
      if (!d.allFinite()) throw Error("mechanics: the linear solve failed (singular stiffness: a body with no supports?)");
      R_old = R_;
      line_search(d, rep);
      scale = residual(rep);
      const Eigen::VectorXd z_new = pre.apply(R_);
      const double beta = std::max(0.0, z_new.dot(R_ - R_old) / zr);
      d = z_new + beta * d;
      if (!(d.dot(R_) > 0.0)) d = z_new;  // not a descent direction: restart
      z = z_new;
      zr = z.dot(R_);
    }
    if (rep.converged) st_.spring_plastic = plastic_trial_;
    return rep;
  }

 private:
  // R = −∂W/∂u at the current u (trial plastic state from the committed one) on the free DOFs; returns the norm
  // of the internal forces (the scale the residual is measured against).
  double residual(SolveReport& rep) {
    ++rep.residual_evaluations;
    const double scale = internal_forces_at(body_, st_, load_, ey_, F_, &plastic_trial_, nullptr, &rep.yielding);
    R_.setZero(nfree_);
    for (std::size_t i = 0; i < body_.size(); ++i)
      for (int p = 0; p < 3; ++p)
        if (dof_[3 * i + p] >= 0) R_[dof_[3 * i + p]] = F_[i][p];
    return scale;
  }
  // u ← u + t d at the t where W's derivative along d vanishes (bracketed, then regula falsi; exact in one step
  // where W is quadratic along d). Along the line each spring's elongation and each particle's volumetric strain
  // are linear in t, e(t) = e₀ + t ė, so W'(t) = Σ k m(e(t)) ė + Σ K_v V ε_v(t) ε̇_v needs no force assembly.
  void line_search(const Eigen::VectorXd& d, SolveReport& rep) {
    const std::size_t n = body_.size();
    std::vector<Vec3> du(n, Vec3::Zero());
    for (std::size_t i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a)
        if (dof_[3 * i + a] >= 0) du[i][a] = d[dof_[3 * i + a]];
    const std::size_t ns = body_.springs.size();
    std::vector<double> e0(ns), de(ns);
    for (std::size_t s = 0; s < ns; ++s) {
      const Spring& sp = body_.springs[s];
      e0[s] = spring_elongation(body_, st_, load_.thermal_strain, s);
      de[s] = (du[sp.j] - du[sp.i]).dot(sp.n);
    }
    std::vector<double> v0, dv;
    if (body_.volumetric_modulus > 0.0) {
      v0.assign(n, 0.0);
      dv.assign(n, 0.0);
      for (std::uint32_t i = 0; i < n; ++i) {
        v0[i] = volumetric_strain(body_, st_, load_.thermal_strain, i);
        for (auto k = body_.vol_start[i]; k < body_.vol_start[i + 1]; ++k)
          dv[i] += body_.vol_g[k].dot(du[body_.vol_nb[k]] - du[i]);
      }
    }
    auto derivative = [&](double t) {
      ++rep.line_search_evaluations;
      double g = 0.0;
      for (std::size_t s = 0; s < ns; ++s)
        if (de[s] != 0.0) g += body_.springs[s].stiffness * return_map(e0[s] + t * de[s], ey_[s]).e * de[s];
      for (std::size_t i = 0; i < dv.size(); ++i)
        if (dv[i] != 0.0) g += body_.volumetric_modulus * body_.volume[i] * (v0[i] + t * dv[i]) * dv[i];
      return g;
    };
    const double g0 = derivative(0.0);  // < 0: d descends
    double t_lo = 0.0, g_lo = g0, t_hi = 1.0, g_hi = derivative(1.0);
    while (g_hi < 0.0 && t_hi < 64.0) {  // still descending at the full step: go further
      t_lo = t_hi;
      g_lo = g_hi;
      t_hi *= 2.0;
      g_hi = derivative(t_hi);
    }
    double t = t_hi;
    if (g_hi > 0.0 && g0 < 0.0) {
      int side = 0;  // Illinois: an end kept twice has its derivative halved, so the bracket closes from both sides
      for (int ls = 0; ls < 40; ++ls) {
        t = t_lo - g_lo * (t_hi - t_lo) / (g_hi - g_lo);
        if (!(t > t_lo && t < t_hi)) t = 0.5 * (t_lo + t_hi);
        const double g = derivative(t);
        if (std::abs(g) < 1e-6 * std::abs(g0)) break;
        if (g < 0.0) {
          t_lo = t;
          g_lo = g;
          if (side == -1) g_hi *= 0.5;
          side = -1;
        } else {
          t_hi = t;
          g_hi = g;
          if (side == 1) g_lo *= 0.5;
          side = 1;
        }
      }
    }
    for (std::size_t i = 0; i < n; ++i) st_.u[i] += t * du[i];
  }

  const Body& body_;
  State& st_;
  const Load& load_;
  const SolveOptions& o_;
  const std::vector<int>& dof_;
  const int nfree_;
  std::vector<double> plastic_trial_, ey_;  // trial plastic elongations; yield elongations (∞: elastic)
  std::vector<Vec3> F_;
  Eigen::VectorXd R_;
};

}  // namespace

struct Equilibrium::Factor {
  Preconditioner pre;
};

struct FactorCache::Entry {
  Eigen::SparseMatrix<double> K;
  std::vector<int> owner;
  std::shared_ptr<const Equilibrium::Factor> factor;
  bool same(const Eigen::SparseMatrix<double>& k, const std::vector<int>& o) const {
    auto equal = [](const auto* a, const auto* b, Eigen::Index n) { return n == 0 || std::memcmp(a, b, sizeof(*a) * n) == 0; };
    return k.rows() == K.rows() && k.cols() == K.cols() && k.nonZeros() == K.nonZeros() && o == owner &&
           equal(k.outerIndexPtr(), K.outerIndexPtr(), K.outerSize() + 1) &&
           equal(k.innerIndexPtr(), K.innerIndexPtr(), K.nonZeros()) && equal(k.valuePtr(), K.valuePtr(), K.nonZeros());
  }
};
FactorCache::FactorCache() = default;
FactorCache::~FactorCache() = default;

Equilibrium::Equilibrium(const Body& body, const std::vector<std::array<std::uint8_t, 3>>& fixed, FactorCache* cache)
    : body_(body), fixed_(fixed) {
  if (fixed.size() != body.size()) throw Error("mechanics: the supports do not belong to this body");
  dof_.assign(3 * body.size(), -1);
  for (std::size_t i = 0; i < body.size(); ++i)
    for (int a = 0; a < 3; ++a)
      if (!fixed[i][a]) dof_[3 * i + a] = nfree_++;
  if (nfree_ == 0) return;
  std::vector<int> owner(static_cast<std::size_t>(nfree_));
  for (std::size_t d = 0; d < dof_.size(); ++d)
    if (dof_[d] >= 0) owner[static_cast<std::size_t>(dof_[d])] = static_cast<int>(d / 3);
  Eigen::SparseMatrix<double> K = elastic_stiffness(body, dof_, nfree_);
  if (cache && cache->last_ && cache->last_->same(K, owner)) {
    factor_ = cache->last_->factor;
    ++cache->reused_;
    return;
  }
  factor_ = std::make_shared<const Factor>(Factor{Preconditioner(K, owner)});
  if (cache) cache->last_.reset(new FactorCache::Entry{std::move(K), std::move(owner), factor_});
}

Equilibrium::~Equilibrium() = default;

SolveReport Equilibrium::solve(State& st, const Load& load, const SolveOptions& o) const {
  if (load.fixed != fixed_) throw Error("mechanics: the load's supports are not those the stiffness was factorised on");
  Minimiser plastic(body_, st, load, o, dof_, nfree_);
  if (!factor_) return plastic.commit_prescribed();
  const Preconditioner& pre = factor_->pre;
  SolveReport predictor;
  if (o.yield_stress && o.elastic_predictor) {
    // The elastic solution first (one step with the exact factor): its displacements are those of the plastic
    // one where the body is free to contract (floating pieces, free surfaces), a start that saves most of the
    // plastic iterations.
    SolveOptions e = o;
    e.yield_stress = nullptr;
    e.tolerance = std::max(o.tolerance, 1e-4);
    State trial = st;
    predictor = Minimiser(body_, trial, load, e, dof_, nfree_).run(pre);
    if (predictor.converged) st.u = trial.u;
  }
  auto rep = plastic.run(pre);
  rep.iterations += predictor.iterations;
  rep.residual_evaluations += predictor.residual_evaluations;
  rep.line_search_evaluations += predictor.line_search_evaluations;
  rep.preconditioner = pre.name();
  return rep;
}

void solve_increments(const Equilibrium& eq, State& st, Load& load, const SolveOptions& o, int steps,
                      const std::function<void(int, Load&)>& set_load,
                      const std::function<void(int, const SolveReport&)>& after, IncrementsDone* at,
                      const std::function<void(const IncrementsDone&)>& on_interrupt) {
  IncrementsDone own;
  IncrementsDone& done = at ? *at : own;
  if (!done.last_step.empty() && done.last_step.size() != st.u.size())
    throw Error("mechanics: the increments' last step does not belong to this body");
  for (; done.next <= steps; ++done.next) {
    if (const int signal = interrupt::received()) {
      if (on_interrupt) on_interrupt(done);
      throw Interrupted(signal);
    }
    const int k = done.next;
    const std::vector<Vec3> before = st.u;
    for (std::size_t i = 0; i < done.last_step.size(); ++i) st.u[i] += done.last_step[i];  // prescribed ones reset
    set_load(k, load);
    after(k, eq.solve(st, load, o));
    done.last_step.resize(st.u.size());
    for (std::size_t i = 0; i < st.u.size(); ++i) done.last_step[i] = st.u[i] - before[i];
  }
}

SolveReport solve(const Body& body, State& st, const Load& load, const SolveOptions& o) {
  return Equilibrium(body, load.fixed).solve(st, load, o);
}

double von_mises(const std::array<double, 6>& s) {
  const double a = s[0] - s[1], b = s[1] - s[2], c = s[2] - s[0];
  return std::sqrt(0.5 * (a * a + b * b + c * c) + 3.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5]));
}

ParticleStress particle_stress(const Body& body, const State& st, const std::vector<double>& eth) {
  const std::size_t n = body.size();
  ParticleStress out;
  out.stress.assign(n, {0, 0, 0, 0, 0, 0});
  out.von_mises.assign(n, 0.0);
  out.plastic_strain.assign(n, 0.0);
  // Plastic strain tensor per particle: least squares of nᵀ E n = p/ℓ over its springs (6 unknowns).
  std::vector<Eigen::Matrix<double, 6, 6>> M(n, Eigen::Matrix<double, 6, 6>::Zero());
  std::vector<Eigen::Matrix<double, 6, 1>> rhs(n, Eigen::Matrix<double, 6, 1>::Zero());
  std::vector<double> mean_abs_plastic(n, 0.0);
  std::vector<int> count(n, 0);
  for (std::size_t s = 0; s < body.springs.size(); ++s) {
    const Spring& sp = body.springs[s];
    const double f = sp.stiffness * spring_elongation(body, st, eth, s);
    const Vec3& v = sp.n;
    const std::array<double, 6> nn{v.x() * v.x(), v.y() * v.y(), v.z() * v.z(), v.y() * v.z(), v.x() * v.z(), v.x() * v.y()};
    for (auto p : {sp.i, sp.j})
      for (int c = 0; c < 6; ++c) out.stress[p][c] += 0.5 * f * sp.length * nn[c] / body.volume[p];
    Eigen::Matrix<double, 6, 1> a;
    a << nn[0], nn[1], nn[2], 2 * nn[3], 2 * nn[4], 2 * nn[5];
    const double pe = st.spring_plastic[s] / sp.length;
    for (auto p : {sp.i, sp.j}) {
      M[p] += a * a.transpose();
      rhs[p] += a * pe;
      mean_abs_plastic[p] += std::abs(pe);
      ++count[p];
    }
  }
  for (std::size_t i = 0; i < n; ++i)
    if (count[i] > 0) mean_abs_plastic[i] /= count[i];
  for (std::size_t i = 0; i < n; ++i) {
    if (body.vol_start[i] != body.vol_start[i + 1]) {
      const double p = body.volumetric_modulus * volumetric_strain(body, st, eth, i);
      for (int c = 0; c < 3; ++c) out.stress[i][c] += p;
    }
    out.von_mises[i] = von_mises(out.stress[i]);
    if (rhs[i].squaredNorm() > 0.0) {
      // Springs along too few directions leave the tensor undetermined: then the mean of |plastic strain| of the
      // springs stands for it.
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(M[i], Eigen::EigenvaluesOnly);
      if (!(eig.eigenvalues()(0) > 1e-2 * eig.eigenvalues()(5))) {
        out.plastic_strain[i] = mean_abs_plastic[i];
        continue;
      }
      const Eigen::Matrix<double, 6, 1> e = M[i].completeOrthogonalDecomposition().solve(rhs[i]);
      const double tr = (e[0] + e[1] + e[2]) / 3.0;
      const double d2 = (e[0] - tr) * (e[0] - tr) + (e[1] - tr) * (e[1] - tr) + (e[2] - tr) * (e[2] - tr) +
                        2.0 * (e[3] * e[3] + e[4] * e[4] + e[5] * e[5]);
      out.plastic_strain[i] = std::sqrt(2.0 / 3.0 * d2);
    }
  }
  return out;
}

void support_free_body(const std::vector<Vec3>& x, Load& load) {
  const std::size_t n = x.size();
  if (n < 3) throw Error("mechanics: a free body needs at least three particles");
  Vec3 c = Vec3::Zero();
  for (const auto& p : x) c += p;
  c /= static_cast<double>(n);
  std::size_t a = 0, b = 0, d = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if ((x[i] - c).squaredNorm() < (x[a] - c).squaredNorm()) a = i;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (x[i].x() - x[a].x() - 0.1 * std::abs(x[i].y() - x[a].y()) - 0.1 * std::abs(x[i].z() - x[a].z()) >
        x[b].x() - x[a].x() - 0.1 * std::abs(x[b].y() - x[a].y()) - 0.1 * std::abs(x[b].z() - x[a].z()))
      b = i;
    if (x[i].y() - x[a].y() - 0.1 * std::abs(x[i].x() - x[a].x()) - 0.1 * std::abs(x[i].z() - x[a].z()) >
        x[d].y() - x[a].y() - 0.1 * std::abs(x[d].x() - x[a].x()) - 0.1 * std::abs(x[d].z() - x[a].z()))
      d = i;
  }
  if (a == b || a == d || b == d) throw Error("mechanics: cannot place the supports of a free body");
  load.fixed[a] = {1, 1, 1};
  load.fixed[b][1] = load.fixed[b][2] = 1;
  load.fixed[d][2] = 1;
}

std::vector<Vec3> remove_rigid_motion(const std::vector<Vec3>& x, const std::vector<Vec3>& u) {
  const std::size_t n = x.size();
  std::vector<Vec3> out(u);
  if (n == 0) return out;
  Vec3 c = Vec3::Zero(), t = Vec3::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    c += x[i];
    t += u[i];
  }
  c /= static_cast<double>(n);
  t /= static_cast<double>(n);
  // u ≈ t + ω × (x − c): normal equations for ω.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Vec3 b = Vec3::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 r = x[i] - c;
    A += r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose();
    b += r.cross(u[i] - t);
  }
  const Vec3 w = A.completeOrthogonalDecomposition().solve(b);
  for (std::size_t i = 0; i < n; ++i) out[i] = u[i] - t - w.cross(x[i] - c);
  return out;
}

Distortion distortion(const std::vector<Vec3>& x, const std::vector<Vec3>& u) {
  Distortion d;
  if (x.empty()) return d;
  double ss = 0.0;
  for (const auto& v : remove_rigid_motion(x, u)) {
    d.max = std::max(d.max, v.norm());
    ss += v.squaredNorm();
  }
  d.rms = std::sqrt(ss / static_cast<double>(x.size()));
  return d;
}

}  // namespace lpbf::mechanics
