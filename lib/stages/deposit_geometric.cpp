// Geometric deposition: sequential drop-and-roll (Visscher & Bolsterli 1972, Nature 239:504; Jodrey & Tory 1979,
// Simulation 32:1). Each sphere falls vertically from above the bed at a random (x, y); on touching a sphere it
// rolls down on it (a great circle in the vertical plane), on touching a second it rolls on both (the circle where
// the two contact spheres meet), on touching a third it stops if the three contacts hold it against gravity
// (all support "forces" λ ≥ 0 in Σ λ_k n_k = e_z, i.e. its weight lies in the cone of the contact normals);
// otherwise it leaves the support(s) that would pull, and goes on. Resting on the floor plane is stable.
// Quasi-static and frictionless: no dynamics, no overlaps (contacts are exact up to round-off).
//
// Every path is a circle arc or a vertical line, and every event on it (a new contact, a support force reaching
// zero, the lowest point of the arc) is a root of K + P cos t + Q sin t, solved in closed form.
#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <random>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>

#include "core/bytes.hpp"
#include "core/error.hpp"
#include "core/interrupt.hpp"
#include "stages/deposit.hpp"

namespace lpbf::stages {

namespace {

constexpr int floor_id = -1;  // plane z = floor_z, normal +z
// walls: -2 x = lo.x (normal +x), -3 x = hi.x (−x), -4 y = lo.y (+y), -5 y = hi.y (−y)

// Uniform grid of cells, periodic (or clamped) in x and y, growing upward in z.
class Grid {
 public:
  Grid(const io::Box& box, double cell, double z0, const std::vector<Vec3>& pos, const std::vector<double>& rad)
      : lo_(box.lo), periodic_(box.periodic[0] && box.periodic[1]), z0_(z0), pos_(pos), rad_(rad) {
    len_[0] = box.hi.x() - box.lo.x();
    len_[1] = box.hi.y() - box.lo.y();
    n_[0] = std::max(1, int(std::floor(len_[0] / cell)));
    n_[1] = std::max(1, int(std::floor(len_[1] / cell)));
    h_[0] = len_[0] / n_[0];
    h_[1] = len_[1] / n_[1];
    hz_ = cell;
  }
  void insert(std::uint32_t i) {
    const Vec3& x = pos_[i];
    const int iz = std::max(0, int(std::floor((x.z() - z0_) / hz_)));
    if (iz >= nz_) {
      nz_ = iz + 1;
      cells_.resize(std::size_t(nz_) * n_[0] * n_[1]);
    }
    cells_[index(cx(x.x()), cy(x.y()), iz)].push_back(Entry{x, rad_[i], i});
  }
  int nz() const { return nz_; }
  int layer_of(double z) const { return int(std::floor((z - z0_) / hz_)); }
  double layer_top(int iz) const { return z0_ + (iz + 1) * hz_; }

  // Relative position of particle j seen from p (minimum image in x, y when periodic).
  Vec3 image(std::uint32_t j, const Vec3& p) const { return image_of(pos_[j], p); }
  Vec3 image_of(const Vec3& x, const Vec3& p) const {
    Vec3 d = x - p;
    if (periodic_) {  // |d| < L: one conditional shift each way
      if (d.x() > 0.5 * len_[0]) d.x() -= len_[0];
      else if (d.x() < -0.5 * len_[0]) d.x() += len_[0];
      if (d.y() > 0.5 * len_[1]) d.y() -= len_[1];
      else if (d.y() < -0.5 * len_[1]) d.y() += len_[1];
    }
    return p + d;
  }

  // Calls f(j, image_of_j seen from p) for every particle in cells overlapping [p − R, p + R] (x, y) and
  // layers [iz0, iz1].
  template <class F>
  void visit(const Vec3& p, double R, int iz0, int iz1, F&& f) const {
    visit_box(p, Vec3(p.x() - R, p.y() - R, 0.0), Vec3(p.x() + R, p.y() + R, 0.0), iz0, iz1, f);
  }
  // The same for the box [lo, hi] (z taken from lo/hi).
  template <class F>
  void visit_aabb(const Vec3& p, const Vec3& lo, const Vec3& hi, F&& f) const {
    visit_box(p, lo, hi, layer_of(lo.z()), layer_of(hi.z()), f);
  }
  template <class F>
  void visit_box(const Vec3& p, const Vec3& lo, const Vec3& hi, int iz0, int iz1, F&& f) const {
    iz0 = std::max(iz0, 0);
    iz1 = std::min(iz1, nz_ - 1);
    if (iz0 > iz1) return;
    int range[2][2];
    for (int a = 0; a < 2; ++a) {
      const double l = a == 0 ? lo_.x() : lo_.y();
      int i0 = int(std::floor((lo[a] - l) / h_[a])), i1 = int(std::floor((hi[a] - l) / h_[a]));
      if (periodic_) {
        if (i1 - i0 + 1 >= n_[a]) i0 = 0, i1 = n_[a] - 1;
      } else {
        i0 = std::max(i0, 0);
        i1 = std::min(i1, n_[a] - 1);
      }
      range[a][0] = i0;
      range[a][1] = i1;
    }
    for (int iz = iz0; iz <= iz1; ++iz)
      for (int iy = range[1][0]; iy <= range[1][1]; ++iy) {
        const int wy = wrap(iy, 1);
        for (int ix = range[0][0]; ix <= range[0][1]; ++ix)
          for (const Entry& e : cells_[index(wrap(ix, 0), wy, iz)]) f(e.id, image_of(e.x, p), e.r);
      }
  }

 private:
  int wrap(int i, int a) const { return ((i % n_[a]) + n_[a]) % n_[a]; }
  int cx(double x) const { return std::clamp(int(std::floor((x - lo_.x()) / h_[0])), 0, n_[0] - 1); }
  int cy(double y) const { return std::clamp(int(std::floor((y - lo_.y()) / h_[1])), 0, n_[1] - 1); }
  std::size_t index(int ix, int iy, int iz) const { return (std::size_t(iz) * n_[1] + iy) * n_[0] + ix; }

  Vec3 lo_;
  bool periodic_;
  double len_[2], h_[2], hz_, z0_;
  int n_[2], nz_ = 0;
  const std::vector<Vec3>& pos_;
  const std::vector<double>& rad_;
  struct Entry {  // a copy of the particle, so a visit reads one cache line per particle
    Vec3 x;
    double r;
    std::uint32_t id;
  };
  std::vector<std::vector<Entry>> cells_;
};

// First t in (t0, t1] where f(t) = K + P cos t + Q sin t = K + S cos(t − α) crosses zero going down; returns
// t1 + 1 when none. The descending root is always t = α + β with β = acos(−K/S) (f' = −S sin β < 0 there).
// c0, s0 = cos t0, sin t0.
double first_descending_root(double K, double P, double Q, double t0, double t1, double c0, double s0) {
  const double S2 = P * P + Q * Q;
  if (K > 0.0 && K * K > S2 * (1.0 + 2e-12)) return t1 + 1.0;  // f >= K − S > 0 everywhere: never touches
  const double S = std::sqrt(S2);
  // Touching (or a hair inside) at the start and moving in: the contact is now.
  const double f0 = K + P * c0 + Q * s0;
  if (f0 <= 1e-12 * (std::abs(K) + S) && -P * s0 + Q * c0 < 0.0) return t0;
  if (S <= 0.0 || std::abs(K) > S) return t1 + 1.0;
  double root = std::atan2(Q, P) + std::acos(std::clamp(-K / S, -1.0, 1.0));
  root -= 2.0 * std::numbers::pi * std::floor((root - t0) / (2.0 * std::numbers::pi));  // into [t0, t0 + 2π)
  if (root <= t0 + 1e-12) root += 2.0 * std::numbers::pi;
  return root <= t1 ? root : t1 + 1.0;
}

struct Support {
  int id;       // >= 0 particle, < 0 plane
  Vec3 centre;  // sphere: image of the particle's centre; plane: a point of the plane
  Vec3 normal;  // plane only
  double dist;  // sphere: r + r_j (contact distance)
  bool plane() const { return id < 0; }
};

class Dropper {
 public:
  Dropper(const io::Box& box, double floor_z, const std::vector<Vec3>& pos, const std::vector<double>& rad,
          const Grid& grid, double r_max)
      : box_(box), floor_z_(floor_z), pos_(pos), rad_(rad), grid_(grid), r_max_(r_max) {}

  // Drops a sphere of radius r from c; returns the resting centre. `stuck` counts giving up on the event limit.
  std::string trace;
  bool debug_ = std::getenv("LPBF_DEBUG_DROP") != nullptr;
  Vec3 drop(Vec3 c, double r, std::mt19937_64& rng, std::size_t& stuck) {
    r_ = r;
    trace.clear();
    auto& contacts = contacts_;
    auto& exclude = exclude_;
    auto& rolling = rolling_;
    contacts.clear();
    exclude.clear();
    for (int event = 0; event < 200; ++event) {
      // Choose the motion on the current contacts.
      if (!choose_motion(c, contacts, rolling, exclude)) return c;  // stable (or stuck: see choose_motion)
      Support hit;
      bool touched = false;
      int left = 0;  // index+1 of a rolling support whose force reached zero
      if (debug_) trace += " [" + std::to_string(contacts.size()) + "->" + std::to_string(rolling.size()) + "]";
      if (rolling.empty()) {
        touched = fall(c, exclude, hit);
        if (!touched) return c;  // cannot happen: the floor stops it
      } else if (rolling.size() == 1) {
        touched = roll_one(c, rolling[0], exclude, hit, rng);
      } else {
        int res = roll_two(c, rolling[0], rolling[1], exclude, hit);
        if (res == 0) return c;  // reached the lowest point of the arc: stable on two
        touched = res == 1;
        if (res >= 2) left = res - 1;
      }
      if (debug_) trace += touched ? " hit " + std::to_string(hit.id) : left ? " left" : " off";
      exclude.clear();
      if (touched) {
        contacts = rolling;
        contacts.push_back(hit);
        if (hit.id == floor_id) return c;
      } else if (left) {
        exclude.push_back(rolling[left - 1].id);
        contacts = rolling;
        contacts.erase(contacts.begin() + (left - 1));
      } else {
        // Rolled off the equator of a single support: fall, not touching it any more.
        exclude.push_back(rolling[0].id);
        contacts.clear();
      }
      refresh(c, contacts);
    }
    ++stuck;
    return c;
  }

 private:
  // Normal of support s at the moving centre c (unit, pointing from the support to c).
  Vec3 normal(const Support& s, const Vec3& c) const {
    return s.plane() ? s.normal : Vec3((c - s.centre) / s.dist);
  }

  void refresh(const Vec3& c, std::vector<Support>& contacts) const {
    for (auto& s : contacts)
      if (!s.plane()) s.centre = grid_.image(std::uint32_t(s.id), c);
  }

  Support plane_support(int id) const {
    Support s;
    s.id = id;
    s.dist = 0.0;
    switch (id) {
      case -1: s.centre = Vec3(0, 0, floor_z_), s.normal = Vec3::UnitZ(); break;
      case -2: s.centre = box_.lo, s.normal = Vec3::UnitX(); break;
      case -3: s.centre = box_.hi, s.normal = -Vec3::UnitX(); break;
      case -4: s.centre = box_.lo, s.normal = Vec3::UnitY(); break;
      default: s.centre = box_.hi, s.normal = -Vec3::UnitY(); break;
    }
    return s;
  }
  bool walls() const { return !(box_.periodic[0] && box_.periodic[1]); }

  // Descent direction when rolling on the supports `set` at c (unit; zero when there is none).
  Vec3 descent(const Vec3& c, const std::vector<Support>& set) const {
    const Vec3 down = -Vec3::UnitZ();
    if (set.empty()) return down;
    if (set.size() == 1) {
      const Vec3 n = normal(set[0], c);
      Vec3 t = down - down.dot(n) * n;
      const double l = t.norm();
      return l > 1e-14 ? Vec3(t / l) : Vec3::Zero();
    }
    Vec3 axis = normal(set[0], c).cross(normal(set[1], c));
    const double l = axis.norm();
    if (l < 1e-14) return Vec3::Zero();
    axis /= l;
    Vec3 t = down.dot(axis) * axis;
    const double lt = t.norm();
    return lt > 1e-14 ? Vec3(t / lt) : Vec3::Zero();
  }

  // Support forces λ for the set at c (Σ λ_k n_k = e_z); false when the normals are degenerate.
  bool forces(const Vec3& c, const std::vector<Support>& set, double* lambda) const {
    if (set.size() == 1) {
      lambda[0] = normal(set[0], c).z();
      return true;
    }
    if (set.size() == 2) {
      const Vec3 n1 = normal(set[0], c), n2 = normal(set[1], c);
      const double c12 = n1.dot(n2), det = 1.0 - c12 * c12;
      if (det < 1e-12) return false;
      lambda[0] = (n1.z() - c12 * n2.z()) / det;
      lambda[1] = (n2.z() - c12 * n1.z()) / det;
      return true;
    }
    Eigen::Matrix3d N;
    for (int k = 0; k < 3; ++k) N.col(k) = normal(set[std::size_t(k)], c);
    if (std::abs(N.determinant()) < 1e-10) return false;
    const Vec3 l = N.partialPivLu().solve(Vec3::UnitZ());
    for (int k = 0; k < 3; ++k) lambda[k] = l[k];
    return true;
  }

  // Picks the supports to move on (empty: free fall). Returns false when the sphere stays where it is.
  std::vector<Support> set_;
  bool choose_motion(const Vec3& c, const std::vector<Support>& contacts, std::vector<Support>& rolling,
                     std::vector<int>& exclude) {
    rolling.clear();
    for (const auto& s : contacts)
      if (s.id == floor_id) return false;
    double lambda[3];
    if (contacts.size() == 3 && forces(c, contacts, lambda) && lambda[0] >= -1e-12 && lambda[1] >= -1e-12 &&
        lambda[2] >= -1e-12)
      return false;  // stable on three
    // Candidate subsets, largest first: pairs, singles, none (indices into contacts; -1 unused).
    static constexpr int subsets[7][2] = {{0, 1}, {0, 2}, {1, 2}, {0, -1}, {1, -1}, {2, -1}, {-1, -1}};
    const int n = int(contacts.size());
    for (const auto& sub : subsets) {
      if (sub[0] >= n || sub[1] >= n) continue;
      if (sub[0] >= 0 && sub[1] < 0 && n == 0) continue;
      std::vector<Support>& set = set_;
      set.clear();
      for (int k : sub)
        if (k >= 0) set.push_back(contacts[std::size_t(k)]);
      // A single plane support (a wall) is a free fall along it.
      if (set.size() == 1 && set[0].plane()) set.clear();
      if (set.size() == 2 && set[0].plane() && set[1].plane()) set.clear();
      if (!set.empty()) {
        if (!forces(c, set, lambda)) continue;
        bool pushing = true;
        for (std::size_t k = 0; k < set.size(); ++k) pushing = pushing && lambda[k] > 1e-12;
        if (!pushing) continue;
      }
      const Vec3 t = descent(c, set);
      if (t.squaredNorm() == 0.0) {
        if (set.size() == 2) return false;  // at the bottom of the arc already: stable on two
        continue;
      }
      bool leaving = true;  // the contacts not in the set must open (or stay tangent) along t
      for (const auto& s : contacts) {
        if (rolling_on(s.id, set)) continue;
        if (normal(s, c).dot(t) < -1e-9) leaving = false;
      }
      if (!leaving) continue;
      rolling = set;
      for (const auto& s : contacts)
        if (!rolling_on(s.id, set)) exclude.push_back(s.id);
      return true;
    }
    return false;  // nothing moves it down: it is held
  }

  template <class Set>
  static bool rolling_on(int id, const Set& rolling) {
    for (const auto& s : rolling)
      if (s.id == id) return true;
    return false;
  }
  // Contacts just left (or tangent) at the start of a path: only roots clearly after the start count for them.
  static bool just_left(int id, const std::vector<int>& exclude) {
    return std::find(exclude.begin(), exclude.end(), id) != exclude.end();
  }
  static constexpr double leave_window = 1e-7;  // rad along an arc (relative length along a fall)

  // Free fall from c; on contact sets `hit` and moves c there.
  bool fall(Vec3& c, const std::vector<int>& exclude, Support& hit) {
    const double R = r_ + r_max_;
    double best_t = c.z() - (floor_z_ + r_);
    int best = floor_id;
    Vec3 best_centre;
    for (int iz = std::min(grid_.layer_of(c.z() + R), grid_.nz() - 1); iz >= 0; --iz) {
      // Spheres in this layer or below touch at a centre height below layer_top + R: nothing higher left.
      if (grid_.layer_top(iz) + R <= c.z() - best_t) break;
      grid_.visit(c, R, iz, iz, [&](std::uint32_t j, const Vec3& x, double rj) {
        const double dist = r_ + rj;
        const double h2 = (c.x() - x.x()) * (c.x() - x.x()) + (c.y() - x.y()) * (c.y() - x.y());
        if (h2 >= dist * dist) return;
        const double t = c.z() - x.z() - std::sqrt(dist * dist - h2);
        if (t < -1e-9 * dist || t >= best_t) return;
        if (just_left(int(j), exclude) && t < leave_window * dist) return;
        best_t = t;
        best = int(j);
        best_centre = x;
      });
    }
    c.z() -= std::max(best_t, 0.0);
    if (best == floor_id) {
      hit = plane_support(floor_id);
    } else {
      hit = Support{best, best_centre, Vec3::Zero(), r_ + rad_[std::size_t(best)]};
    }
    return true;
  }

  // Rolls on one sphere support down its great circle; true on a new contact (c moved there), false when it
  // reaches the equator (c moved there).
  bool roll_one(Vec3& c, const Support& a, const std::vector<int>& exclude, Support& hit, std::mt19937_64& rng) {
    const double Ra = a.dist;
    Vec3 rel = c - a.centre;
    Vec3 u(rel.x(), rel.y(), 0.0);
    double uh = u.norm();
    if (uh < 1e-12 * Ra) {
      std::uniform_real_distribution<double> angle(0.0, 2.0 * std::numbers::pi);
      const double phi = angle(rng);
      u = Vec3(std::cos(phi), std::sin(phi), 0.0);
    } else {
      u /= uh;
    }
    const double theta0 = std::acos(std::clamp(rel.z() / Ra, -1.0, 1.0));
    const double theta1 = std::numbers::pi / 2;
    const double theta0w = theta0 + leave_window;
    const double c0 = std::cos(theta0), s0 = std::sin(theta0), c0w = std::cos(theta0w), s0w = std::sin(theta0w);
    auto at = [&](double th) { return Vec3(a.centre + Ra * (std::sin(th) * u + std::cos(th) * Vec3::UnitZ())); };
    double best = theta1 + 1.0;
    Support cand{0, Vec3::Zero(), Vec3::Zero(), 0.0};
    const std::array<Support, 1> rolling{a};
    // Bounding box of the arc (horizontal reach grows, height falls, monotonically on [θ0, π/2]) plus the reach.
    const Vec3 p0 = at(theta0), p1 = at(theta1);
    const Vec3 pad = Vec3::Constant(r_ + r_max_);
    grid_.visit_aabb(a.centre, p0.cwiseMin(p1) - pad, p0.cwiseMax(p1) + pad, [&](std::uint32_t j, const Vec3& x, double rj) {
                  const double Rx = r_ + rj;
                  const Vec3 d = a.centre - x;
                  const double dd = d.squaredNorm();
                  if (dd >= (Ra + Rx) * (Ra + Rx)) return;
                  if (int(j) == a.id) return;
                  const double K = dd + Ra * Ra - Rx * Rx, P = 2 * Ra * d.z(), Q = 2 * Ra * d.dot(u);
                  const bool w = just_left(int(j), exclude);
                  const double t = first_descending_root(K, P, Q, w ? theta0w : theta0, theta1, w ? c0w : c0,
                                                         w ? s0w : s0);
                  if (t < best) best = t, cand = Support{int(j), x, Vec3::Zero(), Rx};
                });
    auto planes = [&](int id) {
      if (rolling_on(id, rolling)) return;
      Support p = plane_support(id);
      const double K = (a.centre - p.centre).dot(p.normal) - r_, P = Ra * p.normal.z(), Q = Ra * u.dot(p.normal);
      const bool w = just_left(id, exclude);
      const double t = first_descending_root(K, P, Q, w ? theta0w : theta0, theta1, w ? c0w : c0, w ? s0w : s0);
      if (t < best) best = t, cand = p;
    };
    planes(floor_id);
    if (walls())
      for (int id = -2; id >= -5; --id) planes(id);
    if (best <= theta1) {
      c = at(best);
      hit = cand;
      return true;
    }
    c = at(theta1);
    return false;
  }

  // Rolls on two supports along their common circle. Returns 0: stable at the lowest point; 1: new contact
  // (`hit`); 2 / 3: the force of support 1 / 2 reached zero (leave it).
  int roll_two(Vec3& c, const Support& s1, const Support& s2, const std::vector<int>& exclude, Support& hit) {
    // Circle: centre m, axis n, radius rho.
    Vec3 m, axis;
    if (!s1.plane() && !s2.plane()) {
      const Vec3 d = s2.centre - s1.centre;
      const double L = d.norm();
      axis = d / L;
      const double s = (L * L + s1.dist * s1.dist - s2.dist * s2.dist) / (2 * L);
      m = s1.centre + s * axis;
    } else {
      const Support& sp = s1.plane() ? s1 : s2;
      const Support& ss = s1.plane() ? s2 : s1;
      axis = sp.normal;
      const double h = (ss.centre - sp.centre).dot(sp.normal) - r_;
      m = ss.centre - h * sp.normal;
    }
    Vec3 e1 = c - m;
    e1 -= e1.dot(axis) * axis;
    const double rho = e1.norm();
    if (rho < 1e-15) return 0;
    e1 /= rho;
    Vec3 e2 = axis.cross(e1);
    if (e2.z() > 0) e2 = -e2;
    if (std::abs(e2.z()) < 1e-12) return 0;
    const double phi1 = std::atan2(-e2.z(), -e1.z());  // lowest point, in (0, π]
    const double cw = std::cos(leave_window), sw = std::sin(leave_window);
    auto at = [&](double ph) { return Vec3(m + rho * (std::cos(ph) * e1 + std::sin(ph) * e2)); };

    double best = phi1 + 1.0;
    int what = 0;
    Support cand{0, Vec3::Zero(), Vec3::Zero(), 0.0};
    const std::array<Support, 2> rolling{s1, s2};
    // Bounding box of the arc φ ∈ [0, φ1]: endpoints and the per-axis extremes that fall inside the range.
    Vec3 blo = c.cwiseMin(at(phi1)), bhi = c.cwiseMax(at(phi1));
    for (int k = 0; k < 3; ++k) {
      const double psi = std::atan2(e2[k], e1[k]);
      for (double ext : {psi, psi + std::numbers::pi, psi - std::numbers::pi}) {
        if (ext > 0.0 && ext < phi1) {
          const Vec3 q = at(ext);
          blo = blo.cwiseMin(q);
          bhi = bhi.cwiseMax(q);
        }
      }
    }
    const Vec3 pad = Vec3::Constant(r_ + r_max_);
    grid_.visit_aabb(m, blo - pad, bhi + pad, [&](std::uint32_t j, const Vec3& x, double rj) {
                  const double Rx = r_ + rj;
                  const Vec3 d = m - x;
                  const double dd = d.squaredNorm();
                  if (dd >= (rho + Rx) * (rho + Rx)) return;
                  if (int(j) == s1.id || int(j) == s2.id) return;
                  const bool w = just_left(int(j), exclude);
                  const double t = first_descending_root(dd + rho * rho - Rx * Rx, 2 * rho * d.dot(e1),
                                                         2 * rho * d.dot(e2), w ? leave_window : 0.0, phi1,
                                                         w ? cw : 1.0, w ? sw : 0.0);
                  if (t < best) best = t, what = 1, cand = Support{int(j), x, Vec3::Zero(), Rx};
                });
    auto planes = [&](int id) {
      if (rolling_on(id, rolling)) return;
      Support p = plane_support(id);
      const bool w = just_left(id, exclude);
      const double t = first_descending_root((m - p.centre).dot(p.normal) - r_, rho * e1.dot(p.normal),
                                             rho * e2.dot(p.normal), w ? leave_window : 0.0, phi1, w ? cw : 1.0,
                                             w ? sw : 0.0);
      if (t < best) best = t, what = 1, cand = p;
    };
    planes(floor_id);
    if (walls())
      for (int id = -2; id >= -5; --id) planes(id);
    // Support forces along the arc: n_k·e_z = α + β cos φ + γ sin φ; λ_1 ∝ n1z − c12 n2z.
    auto nz_coeffs = [&](const Support& s, double* k) {
      if (s.plane()) {
        k[0] = s.normal.z(), k[1] = 0, k[2] = 0;
      } else {
        k[0] = (m.z() - s.centre.z()) / s.dist, k[1] = rho * e1.z() / s.dist, k[2] = rho * e2.z() / s.dist;
      }
    };
    double k1[3], k2[3];
    nz_coeffs(s1, k1);
    nz_coeffs(s2, k2);
    const double c12 = normal(s1, c).dot(normal(s2, c));
    for (int which = 0; which < 2; ++which) {
      const double* ka = which == 0 ? k1 : k2;
      const double* kb = which == 0 ? k2 : k1;
      const double t = first_descending_root(ka[0] - c12 * kb[0], ka[1] - c12 * kb[1], ka[2] - c12 * kb[2], 0.0,
                                             phi1, 1.0, 0.0);
      if (t < best) best = t, what = 2 + which;
    }
    if (what == 0) {
      c = at(phi1);
      return 0;
    }
    c = at(best);
    if (what == 1) hit = cand;
    return what;
  }

  const io::Box& box_;
  double floor_z_;
  const std::vector<Vec3>& pos_;
  const std::vector<double>& rad_;
  const Grid& grid_;
  double r_max_;
  double r_ = 0.0;
  std::vector<Support> contacts_, rolling_;
  std::vector<int> exclude_;
};

}  // namespace

namespace {

// The drop loop's state between two particles, for a checkpoint (bytes::Writer) or from one (bytes::Reader): the
// particles placed so far (their sizes are the diameters' first ones), the generator, the counters. The grid and
// the lists of floor and placed particles are made again from these, in the same order.
struct DropState {
  std::vector<Vec3> placed;
  std::mt19937_64 rng;
  std::size_t stuck = 0;
  double top = 0.0;  // highest particle top so far: drops start above it

  template <class Archive>
  void transfer(Archive& a) {
    a.label("lpbf-deposit geometric");
    a.list(placed, [&](Vec3& x) { a(x.x()), a(x.y()), a(x.z()); });
    std::string generator;  // the standard's text form of the engine (operator<< / >>)
    if constexpr (!Archive::reading) {
      std::ostringstream s;
      s << rng;
      generator = s.str();
    }
    a(generator);
    if constexpr (Archive::reading) {
      std::istringstream s(generator);
      s >> rng;
      if (!s) a.fail("the random generator's state does not read");
    }
    a(stuck), a(top);
  }
};

}  // namespace

std::vector<Vec3> drop_and_roll(const Particles& floor, const io::Box& box, double floor_z,
                                const std::vector<double>& diameters, std::uint64_t seed, GeometricStats* stats,
                                const Checkpointing* checkpoint) {
  const bool periodic = box.periodic[0] && box.periodic[1];
  if (box.periodic[0] != box.periodic[1])
    throw Error("geometric deposition: x and y must be both periodic or both walls");
  double r_max = 0.0;
  for (double r : floor.radius) r_max = std::max(r_max, r);
  for (double d : diameters) r_max = std::max(r_max, 0.5 * d);
  const Vec3 len = box.hi - box.lo;
  if (len.x() < 8 * r_max || len.y() < 8 * r_max)
    throw Error("geometric deposition: the lateral extent must be at least 4 largest diameters");

  std::vector<Vec3> pos(floor.position);
  std::vector<double> rad(floor.radius);
  pos.reserve(pos.size() + diameters.size());
  rad.reserve(rad.size() + diameters.size());
  DropState state;
  double z0 = floor_z;
  state.top = floor_z;
  for (std::size_t i = 0; i < pos.size(); ++i) {
    z0 = std::min(z0, pos[i].z() - rad[i]);
    state.top = std::max(state.top, pos[i].z() + rad[i]);
  }
  state.rng.seed(seed ^ 0x9E3779B97F4A7C15ULL);
  if (checkpoint && !checkpoint->resume.empty()) {
    bytes::Reader r(checkpoint->resume, "geometric checkpoint");
    state.transfer(r);
    r.expect_end();
    if (state.placed.size() > diameters.size()) r.fail("its state does not fit this run (more particles placed)");
  }
  Grid grid(box, 2.0 * r_max, z0, pos, rad);  // cell = largest diameter: fastest measured (1.4-2.6 r_max)
  for (std::uint32_t i = 0; i < pos.size(); ++i) grid.insert(i);
  auto place = [&](const Vec3& c, double r) {
    pos.push_back(c);
    rad.push_back(r);
    grid.insert(std::uint32_t(pos.size() - 1));
  };
  for (std::size_t k = 0; k < state.placed.size(); ++k) place(state.placed[k], 0.5 * diameters[k]);
  Dropper dropper(box, floor_z, pos, rad, grid, r_max);

  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Vec3>& out = state.placed;
  out.reserve(diameters.size());
  for (std::size_t k = out.size(); k < diameters.size(); ++k) {
    if (interrupt::received()) {  // between two particles: hand the state over (when kept), then stop
      if (checkpoint && checkpoint->save) {
        bytes::Writer w;
        state.transfer(w);
        checkpoint->save(w.take(), "particle " + std::to_string(k) + " of " + std::to_string(diameters.size()));
      }
      throw Interrupted(interrupt::received());
    }
    const double r = 0.5 * diameters[k];
    double x, y;
    if (periodic) {
      x = box.lo.x() + unit(state.rng) * len.x();
      y = box.lo.y() + unit(state.rng) * len.y();
    } else {
      x = box.lo.x() + r + unit(state.rng) * (len.x() - 2 * r);
      y = box.lo.y() + r + unit(state.rng) * (len.y() - 2 * r);
    }
    Vec3 c = dropper.drop(Vec3(x, y, state.top + r + 1e-9), r, state.rng, state.stuck);
    if (periodic) {
      c.x() -= len.x() * std::floor((c.x() - box.lo.x()) / len.x());
      c.y() -= len.y() * std::floor((c.y() - box.lo.y()) / len.y());
    }
    if (c.x() >= box.hi.x() || c.x() < box.lo.x()) c.x() = box.lo.x();
    if (c.y() >= box.hi.y() || c.y() < box.lo.y()) c.y() = box.lo.y();
    if (std::getenv("LPBF_DEBUG_DROP")) {
      for (std::uint32_t j = 0; j < pos.size(); ++j) {
        const double gap = (grid.image(j, c) - c).norm() - r - rad[j];
        if (gap < -1e-6 * r) {
          std::fprintf(stderr, "particle %zu overlaps %u by %g (trace: %s)\n", pos.size(), j, -gap / (2 * r),
                       dropper.trace.c_str());
          break;
        }
      }
    }
    place(c, r);
    state.top = std::max(state.top, c.z() + r);
    out.push_back(c);
  }
  if (stats) stats->stuck = state.stuck;
  return std::move(out);
}

}  // namespace lpbf::stages
