// DEM sedimentation (deposit --method dem): Hertz–Mindlin with restitution damping, Coulomb friction and CDT rolling
// resistance (physics/contact_hertz_mindlin.hpp — the same law as LIGGGHTS' "hertz tangential history"), velocity
// Verlet as LIGGGHTS' nve/sphere, a half Verlet list with skin on a linked-cell grid (Allen & Tildesley ch. 5) that
// carries the tangential-spring history from one list to the next, periodic x/y by image codes stored per entry.
// Inside the Verlet list a near list (the pairs within a tenth of the skin, rebuilt from it without cells when the
// particles may have closed that gap) is all the force loop visits; the force loop runs in batches: a branch-free
// detection pass, a gather, the contact law in SIMD lanes (AVX2 clone where the processor has it), a scatter.
// Optionally (DemOptions::sleep_speed) particles at rest sleep, as in rigid-body engines (Box2D, Bullet: a body
// whose velocity stays below a threshold for a while is frozen until something hits it): a sleeper is not
// integrated, the pairs of two sleepers are left out of the near list when it is built and skipped by the force
// loop until then (their springs kept), and a sleeper wakes when a contact partner moves against it faster than
// the wake speed (the near list is then rebuilt before the next step, with the woken particle's pairs).
//
// State per particle (the figure the report gives is measured from the allocated arrays):
//   position double[3] + radius, 1/m float                  32 B
//   velocity, angular velocity float[3] × 2                  24 B
//   force, torque float[3] × 2                               24 B
//   original index, list offset, near-list offset uint32 × 3 12 B
//   Verlet entries (j + image code, spring float[3])         16 B × ~5.5 (pairs within r_i + r_j + skin, half list)
//   near entries (j + image code + touching flag, entry)      8 B × ~2.8
//   wall pairs (index, spring) for particles near the plane  16 B × a few %
//   sleep state (calm checks in a row, or asleep)             1 B
// ≈ 93 B + 88 B + 22 B ≈ 191 B, plus one fixed 32 kB contact batch. Positions and distances in double; contact
// forces in float (all magnitudes are far inside float's range: overlaps 1e-10..1e-7 m, forces 1e-12..1e-6 N).
#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <random>
#include <sstream>

#include "core/bytes.hpp"
#include "core/error.hpp"
#include "core/interrupt.hpp"
#include "core/triple.hpp"
#include "physics/contact_hertz_mindlin.hpp"
#include "stages/deposit.hpp"

namespace lpbf::stages {

namespace {

struct Pos {
  double x, y, z;
  float r, inv_m;
};
struct Vel {
  float v[3], w[3];
};
struct Frc {
  float f[3], t[3];
};
struct Entry {
  std::uint32_t j;  // index | image code << 28
  float s[3];       // tangential spring (accumulated tangential displacement), m
};
constexpr std::uint32_t index_mask = (1u << 27) - 1;
constexpr std::uint32_t touching_bit = 1u << 27;  // in Near::j: the pair overlapped at the last force evaluation

// A pair of the near list: its partner (index, image code, touching flag) and its entry in the Verlet list.
struct Near {
  std::uint32_t j, q;
};
// A moving particle close enough to the plane to touch it before the next list build, with its spring.
struct WallPair {
  std::uint32_t i;
  float s[3];
};
constexpr std::uint32_t wall_code = 1u << 31, side_wall = 0xFFFFFFFFu;  // Batch::q of wall contacts

// One batch of contacts in structure-of-arrays form (32 kB, so it stays in the L1/L2 cache).
struct Batch {
  static constexpr int capacity = 256;
  int n = 0;
  std::uint32_t i[capacity], q[capacity];  // q: the pair's near-list index, or a wall code
  // Inputs: branch vector d (i to j), h = (r_i + r_j)² − |d|², both bodies' radius and inverse mass, the spring.
  alignas(64) float dx[capacity], dy[capacity], dz[capacity], h[capacity];
  alignas(64) float ri[capacity], rj[capacity], imi[capacity], imj[capacity];
  alignas(64) float sx[capacity], sy[capacity], sz[capacity];  // spring in and out
  alignas(64) float v[3][capacity];  // v_i − v_j
  alignas(64) float o[3][capacity];  // r_i ω_i + r_j ω_j
  alignas(64) float w[3][capacity];  // ω_i − ω_j
  // Outputs: force on i, n × F_t (torque per lever arm), rolling torque on i, overlap.
  alignas(64) float f[3][capacity], t[3][capacity], roll[3][capacity];
  alignas(64) float delta[capacity];
};

// The contact law over a batch, one contact per SIMD lane: no branches (selects only), no aliasing.
template <bool Rolling>
[[gnu::always_inline]] inline void contact_lanes(Batch& b, const physics::HertzMindlin& law, float dt) {
  using V3 = Triple<float>;
  const int n = b.n;
#pragma GCC ivdep
  for (int k = 0; k < n; ++k) {
    const V3 d(b.dx[k], b.dy[k], b.dz[k]);
    const float dist = d.norm();
    const V3 nrm = d * (1.0f / dist);  // unit, from i to j
    const float ri = b.ri[k], rj = b.rj[k];
    const float delta = b.h[k] / (ri + rj + dist);
    // Velocity of i's contact point relative to j's: v_i − v_j + (r_i ω_i + r_j ω_j) × n.
    const V3 vrel = V3(b.v[0][k], b.v[1][k], b.v[2][k]) + V3(b.o[0][k], b.o[1][k], b.o[2][k]).cross(nrm);
    const float vn = vrel.dot(nrm);  // > 0: approaching
    const V3 vt = vrel - vn * nrm;
    // R* = r_i r_j / (r_i + r_j) and m* = 1 / (1/m_i + 1/m_j) with one division; a wall (r_j = 0): R* = r_i.
    const float rsum = ri + rj, imsum = b.imi[k] + b.imj[k];
    const float inv = 1.0f / (rsum * imsum);
    const float reff = rj > 0.f ? ri * rj * imsum * inv : ri;
    const float meff = rsum * inv;
    const auto st = law.stiffness<float>(delta, reff, meff);
    const float fn = physics::HertzMindlin::normal_force(st, delta, vn);
    V3 spring(b.sx[k], b.sy[k], b.sz[k]);
    physics::HertzMindlin::project_spring(spring, nrm);
    spring += vt * dt;
    const V3 ft = law.tangential_force(spring, vt, st, fn);
    b.sx[k] = spring.x(), b.sy[k] = spring.y(), b.sz[k] = spring.z();
    const V3 f = -fn * nrm + ft;
    const V3 t = nrm.cross(ft);  // torque per unit lever arm: r_i n × F_t on i, r_j n × F_t on j
    const V3 roll = Rolling ? law.rolling_torque(V3(b.w[0][k], b.w[1][k], b.w[2][k]), fn, reff) : V3::Zero();
    for (int c = 0; c < 3; ++c) b.f[c][k] = f[c], b.t[c][k] = t[c], b.roll[c][k] = roll[c];
    b.delta[k] = delta;
  }
}

// Built for AVX2 as well as the baseline; the loader picks the clone the processor runs (the same IEEE results:
// no FMA contraction in either).
__attribute__((target_clones("avx2", "default"))) void compute_contacts(Batch& b, const physics::HertzMindlin& law,
                                                                       float dt, bool rolling) {
  if (rolling) contact_lanes<true>(b, law, dt);
  else contact_lanes<false>(b, law, dt);
}

std::string seconds(double t) {
  std::ostringstream s;
  s.precision(4);
  s << t << " s";
  return s.str();
}

class Sediment {
 public:
  Sediment(const Particles& floor, const io::Box& box, double floor_z, const std::vector<double>& diameters,
           double density, const DemOptions& o, std::uint64_t seed)
      : o_(o),
        law_(o.contact),
        box_(box),
        floor_z_(floor_z),
        n_(diameters.size()),
        floor_count_(floor.size()),
        every_(std::max<std::int64_t>(1, o.history_every)),
        limit_(o.steps > 0 ? o.steps : o.max_steps) {
    len_[0] = box.hi.x() - box.lo.x();
    len_[1] = box.hi.y() - box.lo.y();
    for (int c = 0; c < 9; ++c) shift_[c][0] = (c % 3 - 1) * len_[0], shift_[c][1] = (c / 3 - 1) * len_[1];
    periodic_ = box.periodic[0] && box.periodic[1];
    if (box.periodic[0] != box.periodic[1]) throw Error("dem: x and y must be both periodic or both walls");
    const auto& c = o.contact;
    if (!(c.youngs_modulus > 0 && c.poisson_ratio > -1 && c.poisson_ratio < 0.5 && c.restitution > 0 &&
          c.restitution <= 1 && c.friction >= 0 && c.rolling_friction >= 0))
      throw UsageError("dem: contact parameters out of range (E > 0, -1 < nu < 0.5, 0 < e <= 1, mu >= 0)");
    rolling_ = c.rolling_friction > 0.0;
    if (!(o.sleep_speed >= 0.0) || o.sleep_checks < 1 || o.sleep_checks >= asleep_mark || o.sleep_every < 1 ||
        o.sleep_contacts < 0 || !(o.wake_factor >= 1.0))
      throw UsageError("dem: sleep parameters out of range (speed >= 0, 1 <= checks < 255, every >= 1 step, "
                       "contacts >= 0, wake factor >= 1)");
    sleeping_ = o.sleep_speed > 0.0;
    sleep2_ = float(o.sleep_speed * o.sleep_speed);
    wake2_ = float(o.wake_factor * o.wake_factor * o.sleep_speed * o.sleep_speed);

    double d_min = diameters.empty() ? 0.0 : *std::min_element(diameters.begin(), diameters.end());
    double d_max = diameters.empty() ? 0.0 : *std::max_element(diameters.begin(), diameters.end());
    rayleigh_ = physics::rayleigh_time(0.5 * d_min, density, c.youngs_modulus, c.poisson_ratio);
    const double limit = o.dt_limit_fraction * rayleigh_;
    dt_ = o.dt > 0.0 ? o.dt : o.dt_fraction * rayleigh_;
    if (o.dt > limit && !o.force)
      throw UsageError("--dt " + seconds(o.dt) + " is above the stability limit " + seconds(limit) + " (" +
                       std::to_string(o.dt_limit_fraction) + " x the Rayleigh time " + seconds(rayleigh_) +
                       " of the smallest particle); use --force to run anyway");
    if (!(dt_ > 0.0)) throw UsageError("dem: time step must be positive");
    dtf_ = float(dt_);
    skin_ = o.skin > 0.0 ? o.skin : 0.3 * d_min;
    near_skin_ = 0.1 * skin_;
    for (double r : floor.radius) d_max = std::max(d_max, 2.0 * r);
    cell_ = d_max + skin_;
    if (periodic_ && (len_[0] < 3 * cell_ || len_[1] < 3 * cell_))
      throw Error("dem: the lateral extent must be at least 3 x (largest diameter + skin) = " +
                  std::to_string(3 * cell_) + " m");

    // Insertion: random sequential addition into a loose cloud above the floor, largest first.
    double floor_top = floor_z;
    for (std::size_t i = 0; i < floor.size(); ++i)
      floor_top = std::max(floor_top, floor.position[i].z() + floor.radius[i]);
    double solid = 0.0;
    for (double d : diameters) solid += std::numbers::pi / 6.0 * d * d * d;
    const double z_lo = floor_top + std::max(o.insert_gap, 0.5 * d_max);
    const double height =
        o.insert_height > 0.0 ? o.insert_height : std::max(solid / (len_[0] * len_[1] * o.insert_packing), d_max);
    std::vector<std::size_t> order(n_);
    for (std::size_t i = 0; i < n_; ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return diameters[a] > diameters[b]; });
    std::vector<Vec3> at(n_);
    insert(diameters, order, z_lo, height, seed, at);

    // Moving particles first, ordered by insertion cell (locality), then the fixed floor.
    perm_.resize(n_);
    for (std::size_t i = 0; i < n_; ++i) perm_[i] = std::uint32_t(i);
    auto key = [&](std::size_t i) {
      const Vec3& x = at[i];
      return std::make_tuple(int((x.z() - z_lo) / cell_), int((x.y() - box.lo.y()) / cell_),
                             int((x.x() - box.lo.x()) / cell_));
    };
    std::sort(perm_.begin(), perm_.end(), [&](auto a, auto b) { return key(a) < key(b); });
    const std::size_t total = n_ + floor.size();
    pos_.resize(total);
    vel_.assign(total, Vel{{0, 0, 0}, {0, 0, 0}});
    calm_.assign(n_, 0);
    frc_.assign(total, Frc{{0, 0, 0}, {0, 0, 0}});
    for (std::size_t k = 0; k < n_; ++k) {
      const std::size_t i = perm_[k];
      const double r = 0.5 * diameters[i];
      const double m = density * std::numbers::pi / 6.0 * diameters[i] * diameters[i] * diameters[i];
      pos_[k] = Pos{at[i].x(), at[i].y(), at[i].z(), float(r), float(1.0 / m)};
      vel_[k].v[2] = float(-o.insert_velocity);
      energy_bound_ += m * o.gravity * (at[i].z() - floor_z) + 0.5 * m * o.insert_velocity * o.insert_velocity;
    }
    for (std::size_t k = 0; k < floor.size(); ++k) {
      const Vec3& x = floor.position[k];
      pos_[n_ + k] = Pos{x.x(), x.y(), x.z(), float(floor.radius[k]), 0.f};
    }
    wall_z_ = floor_z;
    weight_per_r3_ = density * o.gravity * 4.0 / 3.0 * std::numbers::pi;
    z_guard_[0] = floor_z - 10.0 * cell_;
    z_guard_[1] = z_lo + 10.0 * (height + cell_) + 0.01;  // a thrown fine may fly high; a blown-up run flies further
    for (const Pos& p : pos_) z_guard_[0] = std::min(z_guard_[0], p.z - 10.0 * cell_);
  }

  // The run: from the start (or from a checkpoint's state), steps until settled (or `steps`), a sample every
  // `history_every` steps. An interrupt stops it between two steps (every 64) and hands the state over.
  DemOutcome run(const Checkpointing* checkpoint) {
    DemOutcome out;
    out.dt = dt_;
    out.rayleigh_time = rayleigh_;
    Loop loop;
    if (checkpoint && !checkpoint->resume.empty()) restore(checkpoint->resume, loop, out.history);
    else start(loop, out.history);
    bool settled = false;
    while (loop.step < limit_ && !settled) {
      if (loop.step % 64 == 0 && interrupt::received()) stop(checkpoint, loop, out.history);
      advance(loop);
      if (loop.step % every_ == 0 || loop.step == limit_) settled = sample(loop, out.history);
    }
    return finish(loop, settled, std::move(out));
  }

 private:
  // The run's own variables between two steps; with the arrays and lists, what a checkpoint holds.
  struct Loop {
    std::int64_t step = 0;
    bool synced = true;  // velocities at the full step (false: the second half-kick is deferred to the next kick)
    double moved = 0.0, near_moved = 0.0;  // largest displacement since the last list / near-list build
    double ke0 = 0.0;                      // kinetic energy at step 0 (the progress estimate)
  };

  void start(Loop& loop, DemHistory& history) {
    build();
    forces();
    loop.ke0 = kinetic_energy();
    record(history, 0, loop.ke0);
  }

  // One step of velocity Verlet (kick, drift, forces, kick) as LIGGGHTS' nve/sphere; the closing half-kick of a step
  // is fused with the opening one of the next unless the velocities are needed (samples, the end).
  void advance(Loop& loop) {
    float vmax2 = 0.f;
    const float kick = float(loop.synced ? 0.5 * dt_ : dt_);
    for (std::size_t i = 0; i < n_; ++i) {
      if (calm_[i] == asleep_mark) continue;  // a sleeper stays where it is (its force is incomplete)
      Pos& p = pos_[i];
      Vel& v = vel_[i];
      const Frc& f = frc_[i];
      const float im = kick * p.inv_m, ii = 2.5f * im / (p.r * p.r);
      for (int k = 0; k < 3; ++k) {
        v.v[k] += f.f[k] * im;
        v.w[k] += f.t[k] * ii;
      }
      p.x += dt_ * v.v[0];
      p.y += dt_ * v.v[1];
      p.z += dt_ * v.v[2];
      vmax2 = std::max(vmax2, v.v[0] * v.v[0] + v.v[1] * v.v[1] + v.v[2] * v.v[2]);
    }
    loop.moved += std::sqrt(double(vmax2)) * dt_;
    loop.near_moved += std::sqrt(double(vmax2)) * dt_;
    if (sleeping_ && (loop.step + 1) % o_.sleep_every == 0) doze();
    if (2.0 * loop.moved > skin_) {
      build();
      loop.moved = loop.near_moved = 0.0;
    } else if (2.0 * loop.near_moved > near_skin_ || rewire_) {  // rewire_: a sleeper woke
      build_near();
      loop.near_moved = 0.0;
    }
    forces();
    loop.synced = false;
    if ((loop.step + 1) % every_ == 0 || loop.step + 1 == limit_) {
      half_kick();
      loop.synced = true;
    }
    ++loop.step;
  }

  // A sample (velocities synced): the kinetic energy recorded and checked, the progress; true when settled.
  bool sample(const Loop& loop, DemHistory& history) {
    const double ke = kinetic_energy();
    record(history, loop.step, ke);
    check(loop.step, ke);
    if (o_.progress) {
      const double f = o_.steps > 0 ? double(loop.step) / double(o_.steps)
                                    : std::log(std::max(loop.ke0, 1e-300) / std::max(ke, 1e-300)) /
                                          std::log(std::max(loop.ke0, 1e-300) / (o_.ke_threshold * double(n_)));
      o_.progress(std::clamp(f, 0.0, 1.0));
    }
    return o_.steps == 0 && ke < o_.ke_threshold * double(n_);
  }

  DemOutcome finish(const Loop& loop, bool settled, DemOutcome out) const {
    if (o_.steps == 0 && !settled) {
      std::ostringstream s;
      s << "dem: not settled after " << loop.step << " steps (kinetic energy per particle "
        << out.history.kinetic_energy.back() / double(n_) << " J, threshold " << o_.ke_threshold
        << " J); raise --max-steps or --ke-threshold";
      throw Error(s.str());
    }
    if (o_.steps > 0) settled = out.history.kinetic_energy.back() < o_.ke_threshold * double(n_);
    out.steps = loop.step;
    out.settled = settled;
    out.position.resize(n_);
    out.velocity.resize(n_);
    for (std::size_t k = 0; k < n_; ++k) {
      Vec3 x(pos_[k].x, pos_[k].y, pos_[k].z);
      if (periodic_) {
        x.x() -= len_[0] * std::floor((x.x() - box_.lo.x()) / len_[0]);
        x.y() -= len_[1] * std::floor((x.y() - box_.lo.y()) / len_[1]);
        if (x.x() >= box_.hi.x()) x.x() = box_.lo.x();
        if (x.y() >= box_.hi.y()) x.y() = box_.lo.y();
      }
      out.position[perm_[k]] = x;
      out.velocity[perm_[k]] = Vec3(vel_[k].v[0], vel_[k].v[1], vel_[k].v[2]);
    }
    out.bytes_per_particle = double(bytes()) / double(pos_.size());
    out.asleep = std::size_t(std::count(calm_.begin(), calm_.end(), asleep_mark));
    out.sleeps = sleeps_, out.wakes = wakes_;
    return out;
  }

  // An interrupt between two steps: the state handed over (when the caller keeps checkpoints), then the stop.
  [[noreturn]] void stop(const Checkpointing* checkpoint, Loop& loop, DemHistory& history) {
    if (checkpoint && checkpoint->save) {
      bytes::Writer w;
      transfer(w, loop, history);
      checkpoint->save(w.take(), "DEM step " + std::to_string(loop.step) +
                                     (o_.steps > 0 ? " of " + std::to_string(o_.steps) : std::string()));
    }
    throw Interrupted(interrupt::received());
  }

  void restore(const std::string& state, Loop& loop, DemHistory& history) {
    bytes::Reader r(state, "DEM checkpoint");
    transfer(r, loop, history);
    r.expect_end();
    if (const std::string why = misfit(loop, history); !why.empty())
      r.fail("its state does not fit this run (" + why + ")");
  }

  // Everything the run carries from one step to the next, exactly as in memory, for a checkpoint (bytes::Writer) or
  // from one (bytes::Reader): the particles' arrays in their current order with the permutation, the Verlet list
  // with its springs, the near list with its touching flags, the plane's pairs with their springs, the loop's
  // variables, the history, and the high-water marks of the state figures. (The batch is empty between steps; the
  // constructor derives the rest again from the options, the sizes and the floor.)
  template <class Archive>
  void transfer(Archive& a, Loop& loop, DemHistory& history) {
    a.label("lpbf-deposit dem");
    a(loop.step), a(loop.synced), a(loop.moved), a(loop.near_moved), a(loop.ke0);
    a.list(pos_, [&](Pos& p) { a(p.x), a(p.y), a(p.z), a(p.r), a(p.inv_m); });
    a.list(vel_, [&](Vel& v) { a(v.v), a(v.w); });
    a.list(frc_, [&](Frc& f) { a(f.f), a(f.t); });
    a.list(perm_);
    a.list(offset_);
    a.list(entries_, [&](Entry& e) { a(e.j), a(e.s); });
    a.list(near_offset_);
    a.list(near_, [&](Near& m) { a(m.j), a(m.q); });
    a.list(walls_, [&](WallPair& w) { a(w.i), a(w.s); });
    a.list(calm_), a(rewire_), a(sleeps_), a(wakes_);
    a.list(history.step), a.list(history.time), a.list(history.kinetic_energy);
    a(max_overlap_), a(last_overlap_), a(worst_);
    std::uint64_t marks[3] = {max_walls_, max_entries_, max_near_};
    a(marks);
    max_walls_ = marks[0], max_entries_ = marks[1], max_near_ = marks[2];
  }

  // Why a restored state cannot be this run's (sizes, indices out of range); empty when it fits.
  std::string misfit(const Loop& loop, const DemHistory& history) const {
    const std::size_t total = n_ + floor_count_;
    if (pos_.size() != total || vel_.size() != total || frc_.size() != total || perm_.size() != n_ ||
        calm_.size() != n_)
      return "particle counts";
    if (offset_.size() != n_ + 1 || near_offset_.size() != n_ + 1 || offset_.back() != entries_.size() ||
        near_offset_.back() != near_.size())
      return "list sizes";
    for (std::size_t i = 0; i < n_; ++i)
      if (offset_[i] > offset_[i + 1] || near_offset_[i] > near_offset_[i + 1] || perm_[i] >= n_) return "list offsets";
    for (const Entry& e : entries_)
      if ((e.j & index_mask) >= total || (e.j >> 28) > 8) return "a neighbour";
    for (const Near& m : near_)
      if ((m.j & index_mask) >= total || m.q >= entries_.size()) return "a near pair";
    for (const WallPair& w : walls_)
      if (w.i >= n_) return "a plane pair";
    if (loop.step < 0 || loop.step > limit_ || history.step.empty() || history.time.size() != history.step.size() ||
        history.kinetic_energy.size() != history.step.size())
      return "the step or the history";
    return "";
  }
  void insert(const std::vector<double>& d, const std::vector<std::size_t>& order, double z_lo, double height,
              std::uint64_t seed, std::vector<Vec3>& at) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double cell = *std::max_element(d.begin(), d.end());
    const int nx = std::max(1, int(len_[0] / cell)), ny = std::max(1, int(len_[1] / cell));
    const int nz = std::max(1, int(height / cell));
    std::vector<std::vector<std::uint32_t>> grid(std::size_t(nx) * ny * nz);
    auto cell_of = [&](const Vec3& x, int& ix, int& iy, int& iz) {
      ix = std::clamp(int((x.x() - box_.lo.x()) / len_[0] * nx), 0, nx - 1);
      iy = std::clamp(int((x.y() - box_.lo.y()) / len_[1] * ny), 0, ny - 1);
      iz = std::clamp(int((x.z() - z_lo) / height * nz), 0, nz - 1);
    };
    for (std::size_t i : order) {
      const double r = 0.5 * d[i];
      bool placed = false;
      for (int attempt = 0; attempt < 20000 && !placed; ++attempt) {
        Vec3 x;
        if (periodic_) {
          x.x() = box_.lo.x() + u(rng) * len_[0];
          x.y() = box_.lo.y() + u(rng) * len_[1];
        } else {
          x.x() = box_.lo.x() + r + u(rng) * (len_[0] - 2 * r);
          x.y() = box_.lo.y() + r + u(rng) * (len_[1] - 2 * r);
        }
        x.z() = z_lo + r + u(rng) * std::max(height - 2 * r, 0.0);
        int ix, iy, iz;
        cell_of(x, ix, iy, iz);
        bool free = true;
        for (int dz = -1; dz <= 1 && free; ++dz)
          for (int dy = -1; dy <= 1 && free; ++dy)
            for (int dx = -1; dx <= 1 && free; ++dx) {
              int jx = ix + dx, jy = iy + dy, jz = iz + dz;
              if (jz < 0 || jz >= nz) continue;
              if (periodic_) {
                jx = (jx + nx) % nx;
                jy = (jy + ny) % ny;
              } else if (jx < 0 || jx >= nx || jy < 0 || jy >= ny) {
                continue;
              }
              for (std::uint32_t k : grid[(std::size_t(jz) * ny + jy) * nx + jx]) {
                Vec3 dd = at[k] - x;
                if (periodic_) {
                  dd.x() -= len_[0] * std::round(dd.x() / len_[0]);
                  dd.y() -= len_[1] * std::round(dd.y() / len_[1]);
                }
                const double rs = r + 0.5 * d[k];
                if (dd.squaredNorm() < rs * rs) {
                  free = false;
                  break;
                }
              }
            }
        if (free) {
          at[i] = x;
          grid[(std::size_t(iz) * ny + iy) * nx + ix].push_back(std::uint32_t(i));
          placed = true;
        }
      }
      if (!placed) throw Error("dem: could not insert a loose cloud; lower the insertion packing");
    }
  }

  // Half Verlet list over a linked-cell grid; springs of pairs that stay in the list are carried over.
  void build() {
    const std::size_t total = pos_.size();
    if (periodic_)
      for (std::size_t i = 0; i < n_; ++i) {  // wrap the moving particles (entries store images)
        Pos& p = pos_[i];
        if (!(std::abs(p.x - box_.lo.x()) < 2 * len_[0] && std::abs(p.y - box_.lo.y()) < 2 * len_[1]))
          throw Error("dem: the run blew up: a particle moved more than the box in one list period (dt " +
                      seconds(dt_) + ", Rayleigh time " + seconds(rayleigh_) + ")");
        if (p.x < box_.lo.x()) p.x += len_[0];
        else if (p.x >= box_.hi.x()) p.x -= len_[0];
        if (p.y < box_.lo.y()) p.y += len_[1];
        else if (p.y >= box_.hi.y()) p.y -= len_[1];
      }
    double zmin = 1e300, zmax = -1e300;
    for (const Pos& p : pos_) zmin = std::min(zmin, p.z), zmax = std::max(zmax, p.z);
    // A particle far outside the scene (or not a number) means the run blew up: stop before the grid explodes.
    if (!(zmin >= z_guard_[0] && zmax <= z_guard_[1]))
      throw Error("dem: the run blew up: a particle left the scene (z = " + std::to_string(zmin < z_guard_[0] ? zmin : zmax) +
                  " m; dt " + seconds(dt_) + ", Rayleigh time " + seconds(rayleigh_) + ")");
    const int nx = std::max(1, int(len_[0] / cell_)), ny = std::max(1, int(len_[1] / cell_)),
              nz = std::max(1, int((zmax - zmin) / cell_) + 1);
    const std::size_t cells = std::size_t(nx) * ny * nz;
    std::vector<std::uint32_t> cell_start(cells + 1, 0), cell_of(total), order(total);
    for (std::size_t i = 0; i < total; ++i) {
      const Pos& p = pos_[i];
      const int ix = std::clamp(int((p.x - box_.lo.x()) / len_[0] * nx), 0, nx - 1);
      const int iy = std::clamp(int((p.y - box_.lo.y()) / len_[1] * ny), 0, ny - 1);
      const int iz = std::clamp(int((p.z - zmin) / cell_), 0, nz - 1);
      cell_of[i] = std::uint32_t((std::size_t(iz) * ny + iy) * nx + ix);
      ++cell_start[cell_of[i] + 1];
    }
    for (std::size_t c = 0; c < cells; ++c) cell_start[c + 1] += cell_start[c];
    {
      std::vector<std::uint32_t> fill(cell_start.begin(), cell_start.end() - 1);
      for (std::size_t i = 0; i < total; ++i) order[fill[cell_of[i]]++] = std::uint32_t(i);
    }
    // Renumber the moving particles in cell order (locality for the force loop); inv[new] = old index.
    std::vector<std::uint32_t> inv, rank(n_);
    inv.reserve(n_);
    for (std::uint32_t k : order)
      if (k < n_) inv.push_back(k);
    for (std::size_t k = 0; k < n_; ++k) rank[inv[k]] = std::uint32_t(k);
    permute(pos_, inv);
    permute(vel_, inv);
    permute(calm_, inv);
    // The particles that may touch the plane before the next build, with their springs carried over.
    {
      std::vector<std::array<float, 3>> old(walls_.empty() ? 0 : n_, {0.f, 0.f, 0.f});
      for (const WallPair& w : walls_) old[w.i] = {w.s[0], w.s[1], w.s[2]};
      walls_.clear();
      for (std::size_t k = 0; k < n_; ++k)
        if (pos_[k].z - wall_z_ < double(pos_[k].r) + skin_) {
          WallPair w{std::uint32_t(k), {0.f, 0.f, 0.f}};
          if (!old.empty()) std::copy(old[inv[k]].begin(), old[inv[k]].end(), w.s);
          walls_.push_back(w);
        }
      max_walls_ = std::max(max_walls_, walls_.capacity());
    }
    permute(perm_, inv);
    permute(cell_of, inv);
    for (std::uint32_t& k : order)
      if (k < n_) k = rank[k];
    // The previous list, alive only while this one is built (its springs carry over).
    std::vector<std::uint32_t> old_offset;
    std::vector<Entry> old_entries;
    old_offset.swap(offset_);
    old_entries.swap(entries_);
    offset_.resize(n_ + 1);
    entries_.reserve(old_entries.size() + old_entries.size() / 64 + 64);  // within what fit() leaves alone
    const bool have_old = !old_offset.empty();
    for (std::size_t i = 0; i < n_; ++i) {
      offset_[i] = std::uint32_t(entries_.size());
      const Pos& pi = pos_[i];
      const std::uint32_t ci = cell_of[i];
      const int ix = int(ci % std::uint32_t(nx)), iy = int((ci / std::uint32_t(nx)) % std::uint32_t(ny)),
                iz = int(ci / std::uint32_t(nx * ny));
      for (int dz = -1; dz <= 1; ++dz) {
        const int jz = iz + dz;
        if (jz < 0 || jz >= nz) continue;
        for (int dy = -1; dy <= 1; ++dy) {
          int jy = iy + dy, sy;
          if (!neighbour_cell(jy, ny, sy)) continue;
          for (int dx = -1; dx <= 1; ++dx) {
            int jx = ix + dx, sx;
            if (!neighbour_cell(jx, nx, sx)) continue;
            const std::size_t c = (std::size_t(jz) * ny + jy) * nx + jx;
            const std::uint32_t code = std::uint32_t((sx + 1) + 3 * (sy + 1));
            for (std::uint32_t k = cell_start[c]; k < cell_start[c + 1]; ++k) {
              const std::uint32_t j = order[k];
              if (j < n_ && j <= i) continue;  // moving pairs once, under the lower index
              double d[3];
              if (reach_term(pi, j | (code << 28), skin_, d) <= 0.0) continue;
              Entry e{j | (code << 28), {0.f, 0.f, 0.f}};
              if (have_old) {
                // The pair's spring in the old list: under the old lower index, mirrored if the order flipped.
                const std::uint32_t oi = inv[i], oj = j < n_ ? inv[j] : j;
                const bool flipped = oj < n_ && oj < oi;
                const std::uint32_t owner = flipped ? oj : oi;
                const std::uint32_t key = flipped ? (oi | ((8u - code) << 28)) : (oj | (code << 28));
                for (std::uint32_t q = old_offset[owner]; q < old_offset[owner + 1]; ++q)
                  if (old_entries[q].j == key) {
                    const float sign = flipped ? -1.f : 1.f;
                    for (int c3 = 0; c3 < 3; ++c3) e.s[c3] = sign * old_entries[q].s[c3];
                    break;
                  }
              }
              entries_.push_back(e);
            }
          }
        }
      }
    }
    offset_[n_] = std::uint32_t(entries_.size());
    fit(entries_);
    max_entries_ = std::max(max_entries_, entries_.capacity());
    build_near();
  }

  // The sleep check: an awake particle slower than the sleep speed (and spinning slower, r|ω|) and resting on at
  // least sleep_contacts touching partners (the plane counts) gains a calm check, any other loses its count;
  // sleep_checks in a row and it falls asleep, its velocity zeroed.
  void doze() {
    const std::uint8_t checks = std::uint8_t(o_.sleep_checks);
    std::vector<std::uint8_t> touching(n_, 0);
    auto touch = [&](std::uint32_t k) {
      if (k < n_ && touching[k] < 255) ++touching[k];
    };
    for (std::size_t i = 0; i < n_; ++i)
      for (std::uint32_t m = near_offset_[i]; m < near_offset_[i + 1]; ++m)
        if (near_[m].j & touching_bit) touch(std::uint32_t(i)), touch(near_[m].j & index_mask);
    for (const WallPair& w : walls_)
      if (pos_[w.i].z - wall_z_ < double(pos_[w.i].r)) touch(w.i);
    for (std::size_t i = 0; i < n_; ++i) {
      std::uint8_t& c = calm_[i];
      if (c == asleep_mark) continue;
      if (touching[i] < o_.sleep_contacts) {
        c = 0;
        continue;
      }
      Vel& v = vel_[i];
      const float r2 = pos_[i].r * pos_[i].r;
      const float v2 = v.v[0] * v.v[0] + v.v[1] * v.v[1] + v.v[2] * v.v[2];
      const float w2 = r2 * (v.w[0] * v.w[0] + v.w[1] * v.w[1] + v.w[2] * v.w[2]);
      if (!(v2 < sleep2_ && w2 < sleep2_)) {
        c = 0;
      } else if (++c >= checks) {
        c = asleep_mark;
        v = Vel{{0, 0, 0}, {0, 0, 0}};
        ++sleeps_;
      }
    }
  }

  // Whether a sleeper's partner j (an entry's j with its image code) is frozen with it: another sleeper, or the
  // fixed floor. Such a pair exerts no force and keeps its spring.
  bool frozen_with(std::uint32_t coded_j) const {
    const std::uint32_t j = coded_j & index_mask;
    return j >= n_ || calm_[j] == asleep_mark;
  }

  // A contact of i and j (j may be the fixed floor) whose bodies move apart or together faster than the wake speed:
  // a sleeper among them wakes (from the next step on, with all its pairs).
  void wake(std::uint32_t i, std::uint32_t j) {
    for (std::uint32_t k : {i, j})
      if (k < n_ && calm_[k] == asleep_mark) {
        calm_[k] = 0;
        ++wakes_;
        rewire_ = true;
      }
  }

  // The near list: the entries of the Verlet list whose gap is below near_skin_, by index. The force loop visits
  // only these; it is rebuilt from the Verlet list (cheaply: no cells) whenever the particles may have closed a
  // gap of near_skin_. A pair that leaves it cannot be touching, so its spring is cleared.
  void build_near() {
    near_offset_.resize(n_ + 1);
    near_.clear();
    rewire_ = false;
    for (std::size_t i = 0; i < n_; ++i) {
      near_offset_[i] = std::uint32_t(near_.size());
      const Pos& pi = pos_[i];
      const bool sleeper = calm_[i] == asleep_mark;
      for (std::uint32_t q = offset_[i]; q < offset_[i + 1]; ++q) {
        Entry& e = entries_[q];
        if (sleeper && frozen_with(e.j)) continue;  // left out, spring kept
        double d[3];
        if (reach_term(pi, e.j, near_skin_, d) > 0.0) {
          // A spring is nonzero only for a pair that touched at the last step (it is cleared when they part).
          const bool spring = e.s[0] != 0.f || e.s[1] != 0.f || e.s[2] != 0.f;
          near_.push_back(Near{e.j | (spring ? touching_bit : 0u), q});
        } else {
          e.s[0] = e.s[1] = e.s[2] = 0.f;
        }
      }
    }
    near_offset_[n_] = std::uint32_t(near_.size());
    fit(near_);
    max_near_ = std::max(max_near_, near_.capacity());
  }

  // The force loop, in batches of contacts. A first pass walks the near list: for each pair it computes the branch
  // vector in double and appends it to the batch, advancing the batch count only if the spheres overlap (no branch
  // on the outcome). At each flush a gather adds both bodies' state, the contact law runs over the batch in SIMD
  // lanes (compute_contacts), and a scatter adds forces and torques to both bodies and stores the springs. A plane
  // wall is a partner of infinite radius and mass (r_j = 0, 1/m_j = 0 here) at distance `gap` along its normal.
  void forces() {
    const float weight = float(weight_per_r3_);
    for (std::size_t i = 0; i < n_; ++i)  // m g = ρ g 4/3 π r³ along −z
      frc_[i] = Frc{{0.f, 0.f, -weight * pos_[i].r * pos_[i].r * pos_[i].r}, {0.f, 0.f, 0.f}};
    std::fill(frc_.begin() + std::ptrdiff_t(n_), frc_.end(), Frc{{0, 0, 0}, {0, 0, 0}});  // the fixed floor's reactions
    Batch& b = *batch_;
    b.n = 0;
    Near* near = near_.data();
    const Pos* pos = pos_.data();
    for (std::size_t i = 0; i < n_; ++i) {
      const Pos& pi = pos[i];
      const std::uint32_t end = near_offset_[i + 1];
      const bool sleeper = calm_[i] == asleep_mark;
      int k = b.n;
      for (std::uint32_t m = near_offset_[i]; m < end; ++m) {
        if (k == Batch::capacity) {
          b.n = k;
          flush();
          k = 0;
        }
        Near& nm = near[m];
        if (sleeper && frozen_with(nm.j)) continue;  // no force, spring kept
        double d[3];
        const double h = reach_term(pi, nm.j, 0.0, d);  // > 0: overlap δ = h / (r_i + r_j + |d|)
        b.i[k] = std::uint32_t(i), b.q[k] = m;
        b.dx[k] = float(d[0]), b.dy[k] = float(d[1]), b.dz[k] = float(d[2]), b.h[k] = float(h);
        const bool touching = h > 0.0;
        k += touching;
        // A contact that ended loses its spring: a rare event, so one well-predicted branch.
        if (int((nm.j & touching_bit) != 0) > int(touching)) [[unlikely]] {
          float* spring = entries_[nm.q].s;
          spring[0] = spring[1] = spring[2] = 0.f;
          nm.j &= ~touching_bit;
        }
      }
      b.n = k;
      if (!periodic_ && calm_[i] != asleep_mark) {  // vertical walls of a non-periodic box: no spring history kept for them
        const double d[4] = {pi.x - box_.lo.x(), box_.hi.x() - pi.x, pi.y - box_.lo.y(), box_.hi.y() - pi.y};
        const float none[3] = {0.f, 0.f, 0.f};
        for (int w = 0; w < 4; ++w)
          if (d[w] < pi.r) wall(i, w / 2, w % 2 ? 1.0 : -1.0, d[w], side_wall, none);
      }
    }
    // The plane z = wall_z (a bare plate, or the bottom under a substrate).
    for (std::size_t w = 0; w < walls_.size(); ++w) {
      WallPair& c = walls_[w];
      if (calm_[c.i] == asleep_mark) continue;  // resting on the plane: its spring kept
      const double gap = pos[c.i].z - wall_z_;
      if (gap < pos[c.i].r) wall(c.i, 2, -1.0, gap, wall_code | std::uint32_t(w), c.s);
      else c.s[0] = c.s[1] = c.s[2] = 0.f;
    }
    flush();
    max_overlap_ = std::max(max_overlap_, worst_);
    last_overlap_ = worst_;
    worst_ = 0.0;
  }

  // A wall contact of i: normal along axis `axis` with sign `sign` (towards the wall), centre-to-wall gap `gap`.
  void wall(std::size_t i, int axis, double sign, double gap, std::uint32_t kind, const float* spring) {
    Batch& b = *batch_;
    if (b.n == Batch::capacity) flush();
    const Pos& p = pos_[i];
    const Vel& v = vel_[i];
    const double r = p.r, dist = std::max(gap, 0.01 * r);  // a centre past the wall keeps the normal
    const int k = b.n++;
    b.i[k] = std::uint32_t(i), b.q[k] = kind;
    float* d[3] = {b.dx, b.dy, b.dz};
    for (int c = 0; c < 3; ++c) d[c][k] = c == axis ? float(sign * dist) : 0.f;
    b.h[k] = float((r - gap) * (r + dist));  // so that h / (r + |d|) = r − gap
    b.ri[k] = p.r, b.rj[k] = 0.f, b.imi[k] = p.inv_m, b.imj[k] = 0.f;
    b.sx[k] = spring[0], b.sy[k] = spring[1], b.sz[k] = spring[2];
    for (int c = 0; c < 3; ++c) b.v[c][k] = v.v[c], b.o[c][k] = p.r * v.w[c], b.w[c][k] = v.w[c];
  }

  void flush() {
    gather();
    compute_contacts(*batch_, law_, dtf_, rolling_);
    scatter();
    batch_->n = 0;
  }

  // Both bodies' state for the pair contacts of the batch (wall contacts are filled in by wall()).
  void gather() {
    Batch& b = *batch_;
    const Pos* pos = pos_.data();
    const Vel* vel = vel_.data();
    for (int k = 0; k < b.n; ++k) {
      const std::uint32_t m = b.q[k];
      if (m & wall_code) [[unlikely]] continue;
      const Entry& e = entries_[near_[m].q];
      const std::uint32_t i = b.i[k], j = near_[m].j & index_mask;
      const Pos &pi = pos[i], &pj = pos[j];
      const Vel &vi = vel[i], &vj = vel[j];
      b.ri[k] = pi.r, b.rj[k] = pj.r, b.imi[k] = pi.inv_m, b.imj[k] = pj.inv_m;
      b.sx[k] = e.s[0], b.sy[k] = e.s[1], b.sz[k] = e.s[2];
      for (int c = 0; c < 3; ++c) {
        b.v[c][k] = vi.v[c] - vj.v[c];
        b.o[c][k] = pi.r * vi.w[c] + pj.r * vj.w[c];
        if (rolling_) b.w[c][k] = vi.w[c] - vj.w[c];
      }
      if (sleeping_) {
        const float s2 = b.v[0][k] * b.v[0][k] + b.v[1][k] * b.v[1][k] + b.v[2][k] * b.v[2][k];
        if (s2 > wake2_) [[unlikely]] wake(i, j);
      }
    }
  }

  void scatter() {
    const Batch& b = *batch_;
    float worst = float(worst_);
    for (int k = 0; k < b.n; ++k) {
      const std::uint32_t i = b.i[k], q = b.q[k];
      Frc& fi = frc_[i];
      const float ri = b.ri[k], rj = b.rj[k];
      const float rx = b.roll[0][k], ry = b.roll[1][k], rz = b.roll[2][k];
      fi.f[0] += b.f[0][k], fi.f[1] += b.f[1][k], fi.f[2] += b.f[2][k];
      fi.t[0] += ri * b.t[0][k] + rx, fi.t[1] += ri * b.t[1][k] + ry, fi.t[2] += ri * b.t[2][k] + rz;
      float* s = nullptr;  // side walls keep no spring
      if (!(q & wall_code)) [[likely]] {
        Near& nm = near_[q];
        nm.j |= touching_bit;
        Frc& fj = frc_[nm.j & index_mask];
        fj.f[0] -= b.f[0][k], fj.f[1] -= b.f[1][k], fj.f[2] -= b.f[2][k];
        fj.t[0] += rj * b.t[0][k] - rx, fj.t[1] += rj * b.t[1][k] - ry, fj.t[2] += rj * b.t[2][k] - rz;
        s = entries_[nm.q].s;
      } else if (q != side_wall) {
        s = walls_[q & ~wall_code].s;
      }
      if (s) s[0] = b.sx[k], s[1] = b.sy[k], s[2] = b.sz[k];
      const float dmin = 2.0f * std::min(ri, rj > 0.f ? rj : ri);
      if (b.delta[k] > worst * dmin) [[unlikely]] worst = b.delta[k] / dmin;
    }
    worst_ = worst;
  }

  void half_kick() {
    const float h = float(0.5 * dt_);
    for (std::size_t i = 0; i < n_; ++i) {
      if (calm_[i] == asleep_mark) continue;
      Vel& v = vel_[i];
      const Frc& f = frc_[i];
      const float im = h * pos_[i].inv_m, ii = 2.5f * im / (pos_[i].r * pos_[i].r);
      for (int k = 0; k < 3; ++k) {
        v.v[k] += f.f[k] * im;
        v.w[k] += f.t[k] * ii;
      }
    }
  }

  // A neighbour cell's index j along an axis of n cells: wrapped, with the image shift s = ±1, in a periodic box;
  // false outside a walled one.
  bool neighbour_cell(int& j, int n, int& s) const {
    s = 0;
    if (j >= 0 && j < n) return true;
    if (!periodic_) return false;
    s = j < 0 ? -1 : 1;
    j -= s * n;
    return true;
  }

  // (r_i + r_j + extra)² − |d|² for the branch vector d from i to the image of j named by `code` (index | image
  // << 28), which it stores: > 0 when the spheres, grown by `extra` together, overlap. Positions in double.
  LPBF_INLINE double reach_term(const Pos& pi, std::uint32_t code, double extra, double d[3]) const {
    const Pos& pj = pos_[code & index_mask];
    const double* sh = shift_[code >> 28];
    d[0] = pj.x + sh[0] - pi.x, d[1] = pj.y + sh[1] - pi.y, d[2] = pj.z - pi.z;
    const double rs = double(pi.r) + double(pj.r) + extra;
    return rs * rs - (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  }

  // Lists live between builds at (nearly) their size: a vector that grew by doubling gives its slack back.
  template <class T>
  static void fit(std::vector<T>& v) {
    if (v.capacity() > v.size() + v.size() / 32 + 64) v.shrink_to_fit();
  }

  // The moving particles' part of v in the new order: v[new] = v[inv[new]].
  template <class T>
  void permute(std::vector<T>& v, const std::vector<std::uint32_t>& inv) const {
    std::vector<T> moved(v.begin(), v.begin() + std::ptrdiff_t(n_));
    for (std::size_t k = 0; k < n_; ++k) v[k] = moved[inv[k]];
  }

  double kinetic_energy() const {
    double ke = 0.0;
    for (std::size_t i = 0; i < n_; ++i) {
      const Vel& v = vel_[i];
      ke += 0.5 / double(pos_[i].inv_m) * (double(v.v[0]) * v.v[0] + double(v.v[1]) * v.v[1] + double(v.v[2]) * v.v[2]);
    }
    return ke;
  }

  void record(DemHistory& history, std::int64_t step, double ke) const {
    history.step.push_back(step);
    history.time.push_back(double(step) * dt_);
    history.kinetic_energy.push_back(ke);
  }

  // Blow-up detection: a NaN, kinetic energy above what gravity and the insertion can supply, or overlaps beyond
  // the allowed fraction of a diameter.
  void check(std::int64_t step, double ke) const {
    std::ostringstream s;
    if (!std::isfinite(ke)) s << "kinetic energy is not finite";
    else if (ke > 1.5 * energy_bound_ + 1e-30)
      s << "kinetic energy " << ke << " J exceeds the " << energy_bound_ << " J gravity and insertion can supply";
    else if (last_overlap_ > o_.max_overlap)
      s << "an overlap reached " << last_overlap_ << " of a diameter (limit " << o_.max_overlap << ")";
    else
      return;
    throw Error("dem: the run blew up at step " + std::to_string(step) + ": " + s.str() + " (dt " + seconds(dt_) +
                ", Rayleigh time " + seconds(rayleigh_) + ")");
  }

  std::size_t bytes() const {
    return pos_.capacity() * sizeof(Pos) + vel_.capacity() * sizeof(Vel) + frc_.capacity() * sizeof(Frc) +
           max_walls_ * sizeof(WallPair) + offset_.capacity() * 4 + perm_.capacity() * 4 +
           max_entries_ * sizeof(Entry) +  // one neighbour list between builds (two only while building)
           max_near_ * sizeof(Near) + near_offset_.capacity() * 4 + calm_.capacity();
  }

  const DemOptions& o_;
  const physics::HertzMindlin law_;
  bool rolling_ = false;
  const io::Box& box_;
  double floor_z_, wall_z_ = 0.0;
  std::size_t n_, floor_count_;  // moving particles (first in the arrays), then the fixed floor's
  std::int64_t every_, limit_;    // steps between samples; the last step
  double len_[2];
  bool periodic_ = true;
  double rayleigh_, dt_, skin_, cell_;
  float dtf_ = 0.f;
  double energy_bound_ = 0.0;
  double z_guard_[2] = {0.0, 0.0};
  double max_overlap_ = 0.0, last_overlap_ = 0.0;
  std::vector<std::uint32_t> perm_;  // original index of each moving particle
  std::vector<Pos> pos_;
  std::vector<Vel> vel_;
  std::vector<Frc> frc_;
  std::vector<WallPair> walls_;
  std::size_t max_walls_ = 0;
  std::vector<std::uint32_t> offset_;
  std::vector<Entry> entries_;
  std::size_t max_entries_ = 0;
  std::unique_ptr<Batch> batch_ = std::make_unique<Batch>();
  double shift_[9][2];  // periodic image offsets by image code
  double worst_ = 0.0;  // largest overlap / smaller diameter of this step so far
  double weight_per_r3_ = 0.0;  // ρ g 4π/3: a moving sphere's weight is this × r³
  double near_skin_ = 0.0;     // m, of the near list (a tenth of the Verlet skin)
  std::vector<Near> near_;
  std::vector<std::uint32_t> near_offset_;
  std::size_t max_near_ = 0;
  // Sleeping: per moving particle its calm checks in a row, or asleep_mark; the squared sleep and wake speeds; the
  // counts for the report.
  static constexpr std::uint8_t asleep_mark = 255;
  std::vector<std::uint8_t> calm_;
  bool sleeping_ = false, rewire_ = false;
  float sleep2_ = 0.f, wake2_ = 0.f;
  std::int64_t sleeps_ = 0, wakes_ = 0;
};

}  // namespace

DemOutcome sediment(const Particles& floor, const io::Box& box, double floor_z, const std::vector<double>& diameters,
                    double density, const DemOptions& options, std::uint64_t seed,
                    const Checkpointing* checkpoint) {
  if (diameters.empty()) return {};
  if (floor.size() + diameters.size() >= (1u << 27)) throw Error("dem: too many particles (2^27)");
  Sediment s(floor, box, floor_z, diameters, density, options, seed);
  return s.run(checkpoint);
}

}  // namespace lpbf::stages
