// lpbf-scan's stage; see scan.hpp for the model and its sources.
#include "stages/scan.hpp"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <optional>
#include <sstream>
#include <tuple>
#include <unordered_map>

#include "core/bytes.hpp"
#include "core/error.hpp"
#include "core/interrupt.hpp"
#include "core/units.hpp"
#include "physics/latent_heat.hpp"

namespace lpbf::stages {

// "+x=fixed:303K", "-z=convective:20W/m^2/K:303K", "top=adiabatic".
void parse_face_condition(const std::string& text, FaceConditions& faces) {
  const auto eq = text.find('=');
  if (eq == std::string::npos) throw UsageError("--bc: expected FACE=KIND[:...] (" + text + ")");
  const std::string face = text.substr(0, eq);
  static const std::map<std::string, int> names{{"-x", 0}, {"+x", 1}, {"-y", 2}, {"+y", 3}, {"-z", 4},
                                                {"+z", 5}, {"bottom", 4}, {"top", 5}, {"xmin", 0}, {"xmax", 1},
                                                {"ymin", 2}, {"ymax", 3}, {"zmin", 4}, {"zmax", 5}};
  auto it = names.find(face);
  if (it == names.end()) throw UsageError("--bc: unknown face '" + face + "' (use -x +x -y +y -z +z, top, bottom)");
  std::vector<std::string> parts;
  std::stringstream ss(text.substr(eq + 1));
  for (std::string s; std::getline(ss, s, ':');) parts.push_back(s);
  FaceCondition fc;
  if (parts.empty()) throw UsageError("--bc: missing kind (" + text + ")");
  if (parts[0] == "adiabatic" && parts.size() == 1) {
    fc.kind = FaceCondition::Kind::adiabatic;
  } else if (parts[0] == "fixed" && parts.size() == 2) {
    fc.kind = FaceCondition::Kind::fixed_temperature;
    fc.temperature = units::parse_as(parts[1], units::temperature, "--bc " + face);
  } else if (parts[0] == "convective" && parts.size() == 3) {
    fc.kind = FaceCondition::Kind::convective;
    fc.h = units::parse_as(parts[1], units::heat_transfer_coefficient, "--bc " + face);
    fc.temperature = units::parse_as(parts[2], units::temperature, "--bc " + face);
  } else {
    throw UsageError("--bc: expected adiabatic, fixed:T or convective:h:T (" + text + ")");
  }
  faces[static_cast<std::size_t>(it->second)] = fc;
}

bool scannable(const io::StageFile& bed) {
  return bed.stage == "scrape" || bed.stage == "cool" || (bed.stage == "deposit" && bed.layer.thickness == 0.0);
}

double EnergyLedger::scale() const {
  return std::max({delivered, std::abs(stored_sensible + stored_latent), lost(), 1e-300});
}
double EnergyLedger::conservation_error() const {
  return std::abs(integrated - stored_sensible - stored_latent - lost()) / scale();
}
double EnergyLedger::source_error() const { return std::abs(absorbed() - integrated) / scale(); }

namespace {

std::string fmt(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

// One piece of the laser's timeline.
struct Segment {
  io::Vec2 from, to;
  double t0 = 0.0, t1 = 0.0;
  double power = 0.0;  // W (0: laser off)
  double speed = 0.0;  // m/s (0: stationary)
  bool expose = false;
  io::Vec2 at(double t) const {
    if (t1 <= t0) return to;
    const double u = std::clamp((t - t0) / (t1 - t0), 0.0, 1.0);
    return from + u * (to - from);
  }
};

std::vector<Segment> timeline(const io::LaserLayer& layer, const ScanOptions& o, double& exposed_length) {
  std::vector<Segment> segs;
  io::Vec2 at = layer.start;
  double t = 0.0;
  exposed_length = 0.0;
  for (const auto& m : layer.moves) {
    Segment s;
    s.from = at;
    s.t0 = t;
    if (m.kind == io::MoveKind::dwell) {
      s.to = at;
      s.power = m.power;
      s.t1 = t + m.duration;
    } else {
      s.to = m.to;
      const double len = (m.to - at).norm();
      s.expose = m.kind == io::MoveKind::expose;
      s.power = s.expose ? (o.power ? *o.power : m.power) : 0.0;
      s.speed = s.expose && o.speed ? *o.speed : m.speed;
      if (len > 0.0 && !(s.speed > 0.0))
        throw Error("scan path: a move of layer " + std::to_string(layer.index) + " has no speed");
      s.t1 = t + (len > 0.0 ? len / s.speed : 0.0);
      if (s.expose) exposed_length += len;
    }
    if (s.t1 > s.t0) segs.push_back(s);
    t = s.t1;
    at = s.to;
  }
  return segs;
}

// The layer of the path to scan (a single dwell with the laser off for a cooling), with its checks.
io::LaserLayer layer_to_scan(const io::StageFile& bed, const io::LaserPath& path, const ScanOptions& o) {
  const int index = o.layer > 0 ? o.layer : bed.layer.index;
  if (o.laser_off) {
    io::LaserLayer dwell;
    dwell.index = index;
    dwell.moves.push_back({io::MoveKind::dwell, io::Vec2::Zero(), 0.0, 0.0, o.max_time});
    return dwell;
  }
  for (const auto& l : path.layers)
    if (l.index == index) return l;
  std::string have;
  for (const auto& l : path.layers) have += (have.empty() ? "" : ",") + std::to_string(l.index);
  throw Error("the scan path has no layer " + std::to_string(index) + " (layers: " + (have.empty() ? "none" : have) +
              ")");
}

void check_bed(const io::StageFile& bed, const ScanOptions& o) {
  if (o.laser_off) {
    if (bed.stage != "scan" && bed.stage != "cool")
      throw Error("lpbf-cool cools a scanned (or cooled) bed; this file was written by stage '" + bed.stage + "'");
    if (!(o.max_time > 0.0)) throw UsageError("the cooling time (or its cap) must be positive");
  } else if (!scannable(bed)) {
    throw Error("lpbf-scan scans a scraped or cooled bed (or a bare plate); this file was written by stage '" +
                bed.stage + "' (run lpbf-scrape first)");
  }
  if (bed.particles.size() == 0) throw Error("the bed has no particles");
  bed.particles.validate();
  if (!(o.spot_radius > 0.0)) throw UsageError("--spot-radius must be positive (" + fmt(o.spot_radius) + ")");
  if (o.active_far_steps < 1 || o.active_rebuild_steps < 1 || o.active_far_tiers < 1)
    throw UsageError("--active-far-steps, --active-far-tiers and --active-rebuild-steps must be at least 1");
  if (o.active_far_tiers > 1 && o.active_far_steps < 2)
    throw UsageError("--active-far-tiers " + std::to_string(o.active_far_tiers) +
                     " splits the far field by --active-far-steps: it needs --active-far-steps 2 or more");
  if (o.active_far_steps > 1 && !o.active_region)
    throw UsageError("--active-far-steps " + std::to_string(o.active_far_steps) +
                     " integrates the active region's far part: it needs --active-region");
  if (o.active_far_steps > 1 && o.scheme != thermal::Scheme::explicit_euler)
    throw UsageError("--active-far-steps " + std::to_string(o.active_far_steps) +
                     " is a multirate explicit scheme: it needs --scheme explicit");
}

void check_path_inside(const std::vector<Segment>& segs, const Vec3& blo, const Vec3& bhi, int layer) {
  const double tol = 1e-9;
  for (const auto& s : segs)
    if (s.expose && s.power > 0.0)
      for (const auto& q : {s.from, s.to})
        if (q.x() < blo.x() - tol || q.x() > bhi.x() + tol || q.y() < blo.y() - tol || q.y() > bhi.y() + tol)
          throw Error("the scan path of layer " + std::to_string(layer) + " exposes (" + fmt(q.x()) + ", " +
                      fmt(q.y()) + ") m, outside the bed [" + fmt(blo.x()) + ", " + fmt(bhi.x()) + "] x [" +
                      fmt(blo.y()) + ", " + fmt(bhi.y()) + "] m");
}

// The implicit cooling steps (laser off): their length, and when the bed reaches its target.
// - Without an error bound (step_error 0): grow by 1.25 a step while no temperature moves by more than
//   max_step_change in one, halve when one does.
// - With one: the local error of the backward-Euler step is estimated from its distance to the explicit predictor of
//   the step before (Milne's device: predictor and corrector of the same order, Hairer, Nørsett & Wanner 1993,
//   Solving ODEs I, §III.5), err = max_i dt/(dt + dt_prev) |T_i − (T_i,prev + dt · rate_i,prev)| ≈ ½ dt² |T''|, and
//   the next step is dt · 0.9 √(step_error / err), between 0.5 and max_step_growth times this one, and halved past
//   max_step_change.
// - Near a target the next step is cut to what the hottest particle's last rate needs to reach half the tolerance
//   above it (its cooling slows, so the rate over-estimates it and the steps approach from above): the bed written
//   is at the target, not below it.
class CoolingSteps {
 public:
  CoolingSteps(double first, double cap, const ScanOptions& o) : dt_(first), cap_(cap), o_(o) {}
  double next() const { return dt_; }
  // After a step of length dt ending at time t, from `before` to `after`: sizes the next step, and returns the time
  // the hottest particle crossed target + tolerance when it did in this step (interpolated within it).
  std::optional<double> after_step(double t, double dt, const std::vector<double>& before,
                                   const std::vector<double>& after) {
    const std::size_t n = after.size();
    double change = 0.0, hottest = 0.0, hottest_before = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      change = std::max(change, std::abs(after[i] - before[i]));
      hottest = std::max(hottest, after[i]);
      hottest_before = std::max(hottest_before, before[i]);
    }
    double factor = 1.25;
    if (o_.step_error > 0.0) {
      if (rate_.size() == n) {
        double err = 0.0;
        const double w = dt / (dt + dt_prev_);
        for (std::size_t i = 0; i < n; ++i)
          err = std::max(err, w * std::abs(after[i] - before[i] - dt * rate_[i]));
        factor = std::clamp(0.9 * std::sqrt(o_.step_error / std::max(err, 1e-300)), 0.5,
                            std::max(1.25, o_.max_step_growth));
      }
      rate_.resize(n);
      for (std::size_t i = 0; i < n; ++i) rate_[i] = (after[i] - before[i]) / dt;
      dt_prev_ = dt;
    }
    if (change > o_.max_step_change) factor = std::min(factor, 0.5);
    dt_ = std::min(factor * dt_, cap_);
    if (!(o_.stop_temperature > 0.0)) return std::nullopt;
    const double limit = o_.stop_temperature + o_.stop_tolerance;
    if (hottest <= limit) {
      const double u =
          hottest_before > hottest ? std::clamp((hottest_before - limit) / (hottest_before - hottest), 0.0, 1.0) : 1.0;
      return t - dt + u * dt;
    }
    if (hottest_before > hottest)
      dt_ = std::min(dt_, (hottest - (o_.stop_temperature + 0.5 * o_.stop_tolerance)) / ((hottest_before - hottest) / dt));
    return std::nullopt;
  }
  template <class Archive>
  void transfer(Archive& a) {
    a.label("cooling steps");
    a(dt_), a.list(rate_), a(dt_prev_);
  }

 private:
  double dt_, cap_;
  const ScanOptions& o_;
  std::vector<double> rate_;
  double dt_prev_ = 0.0;
};

// Columns of a 2-D grid over x, y holding particle indices (the active window).
struct ColumnGrid {
  double x0 = 0, y0 = 0, cell = 1;
  int nx = 1, ny = 1;
  std::vector<std::vector<std::uint32_t>> cells;
  void init(double xlo, double ylo, double xhi, double yhi, double c) {
    x0 = xlo;
    y0 = ylo;
    cell = c;
    nx = std::max(1, static_cast<int>(std::ceil((xhi - xlo) / c)));
    ny = std::max(1, static_cast<int>(std::ceil((yhi - ylo) / c)));
    cells.assign(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny), {});
  }
  int ix(double x) const { return std::clamp(static_cast<int>(std::floor((x - x0) / cell)), 0, nx - 1); }
  int iy(double y) const { return std::clamp(static_cast<int>(std::floor((y - y0) / cell)), 0, ny - 1); }
  std::vector<std::uint32_t>& at(int i, int j) { return cells[static_cast<std::size_t>(j) * nx + i]; }
  void insert(std::uint32_t p, double x, double y) { at(ix(x), iy(y)).push_back(p); }
  template <class F>
  void for_columns(double cx, double cy, double r, F&& f) {
    const int i0 = ix(cx - r), i1 = ix(cx + r), j0 = iy(cy - r), j1 = iy(cy + r);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) f(i, j);
  }
};

// The part of the network integrated each step (explicit scheme): the particles within the beam's reach plus a
// margin (down to `floor`: the beam's window need not reach the cold layers deep below, whose particles join once
// they are hot), those still away from their initial temperature, and every particle with a source; their links
// and the neighbours across them (which receive the flux: energy is conserved exactly), their baths and surfaces.
//
// Multirate far field (far_steps > 1): a core particle without a source whose own explicit bound is at least
// far_steps^t times the step's bound (the highest such t, up to far_tiers) is in far tier t: it still receives,
// every step, the flux of its links to the particles of lower tiers, but its links to particles of its own or higher
// tiers (and to the cold particles outside), its baths and its surface are integrated together with its tier's in
// one catch-up step over the time since the tier's last one, taken before that time exceeds the tier's own bound
// (Solver::step_far). Each link belongs to one part (the lower tier of its two ends), so energy is conserved
// exactly; each part is a positivity-preserving explicit step of its own links (the catch-up no longer than its
// particles' bound), so their sequence obeys the maximum principle: an operator splitting of the network by link (a
// multirate explicit scheme; Gear & Wells 1984, BIT 24:484, for the idea; geometric tiers as in local time
// stepping). The far links lag by at most one catch-up, which is their own stable step: where the bed is dense and
// cold the bound is many times the one the melt sets for the step. A particle under the beam's window is never far
// when it can receive the beam: it lies above `near_floor` (the source reaches a layer under the layer's bottom at
// most: HeatSource).
class ActiveRegion {
 public:
  ActiveRegion(const thermal::BedNetwork& bn, const Particles& p, double reach, double margin, double threshold,
               double floor, double near_floor, int rebuild_steps, int far_steps, int far_tiers)
      : bn_(bn), p_(p), window_(reach + margin), near_reach_(reach + 0.5 * margin), margin_(margin),
        threshold_(threshold), near_floor_(near_floor), rebuild_steps_(rebuild_steps), far_steps_(far_steps),
        tiers_(far_steps > 1 ? 1 + static_cast<std::size_t>(far_tiers) : 1), mark_(p.size(), 0),
        touched_flag_(p.size(), 0), particle_bits_(p.size() / 64 + 1, 0), link_bits_(bn.network.links() / 64 + 1, 0) {
    for (auto& tier : tiers_) tier.in.assign(p.size(), 0);
    grid_.init(bn.lo.x(), bn.lo.y(), bn.hi.x(), bn.hi.y(), std::max(bn.d50, 1e-12));
    for (std::size_t i = 0; i < p.size(); ++i)
      if (p.position[i].z() >= floor) grid_.insert(static_cast<std::uint32_t>(i), p.position[i].x(), p.position[i].y());
  }
  // Whether the next update() rebuilds the subsets: every rebuild_steps steps (a particle that became hot as an
  // endpoint joins the core then), or when the beam moved a quarter of the
  // margin, switched on or off, or a source particle is not a near core particle (between rebuilds the update is
  // conservative either way). The far tiers' pending time is caught up before a rebuild.
  bool due(const io::Vec2& c, bool laser_on, const std::vector<std::uint32_t>& sources) const {
    bool rebuild = !built_ || steps_ >= rebuild_steps_ || laser_on != built_on_ || (c - built_at_).norm() > 0.25 * margin_;
    for (auto i : sources) rebuild = rebuild || mark_[i] != 1;
    return rebuild;
  }
  // bound(i): particle i's own explicit bound (s); step_bound: the bound that sizes the step.
  template <class Bound>
  void update(const io::Vec2& c, bool laser_on, const std::vector<double>& T, const std::vector<double>& T0,
              const std::vector<std::uint32_t>& sources, Bound&& bound, double step_bound) {
    if (!due(c, laser_on, sources)) return;
    if (pending() > 0.0) throw Error("active region: rebuilt with far time pending (catch up first)");
    hot_.clear();
    for (const auto& tier : tiers_)
      for (auto i : tier.set.particles) {
        if (mark_[i] != 0 && std::abs(T[i] - T0[i]) > threshold_) hot_.push_back(i);
        mark_[i] = 0;
      }
    build(c, laser_on, sources, bound, step_bound);
    for (const auto& tier : tiers_)
      for (auto i : tier.set.particles)
        if (!touched_flag_[i]) {
          touched_flag_[i] = 1;
          touched_.push_back(i);
        }
    built_ = true;
    built_at_ = c;
    built_on_ = laser_on;
    steps_ = 0;
    ++rebuilds_;
  }
  // The step (dt) is taken on the near subset as it stands; each far tier's pending time grows by it.
  void stepped(double dt) {
    ++steps_;
    size_sum_ += static_cast<double>(subset().particles.size());
    ++updates_;
    for (std::size_t t = 1; t < tiers_.size(); ++t)
      if (!tiers_[t].set.particles.empty()) tiers_[t].pending += dt;
  }
  // The far tiers' catch-ups, step(pending time, tier's subset) for each: every tier with pending time (`all`, before
  // a rebuild and at the end), or those whose pending time would pass their bound at a next step of length dt.
  template <class Step>
  void catch_up(bool all, double dt, Step&& step) {
    for (std::size_t t = 1; t < tiers_.size(); ++t) {
      Tier& tier = tiers_[t];
      if (!(tier.pending > 0.0) || !(all || tier.pending + dt > tier.bound)) continue;
      step(tier.pending, tier.set);
      tier.pending = 0.0;
      ++catch_ups_;
      far_sum_ += static_cast<double>(tier.set.particles.size());
    }
  }
  const thermal::Subset& subset() const { return tiers_[0].set; }  // the near part: integrated every step
  double pending() const {  // s of far time not yet integrated (the longest of the tiers')
    double p = 0.0;
    for (const auto& tier : tiers_) p = std::max(p, tier.pending);
    return p;
  }
  const std::vector<std::uint32_t>& touched() const { return touched_; }  // every particle a subset held
  double mean_size() const { return updates_ ? size_sum_ / static_cast<double>(updates_) : 0.0; }
  double mean_far_size() const { return catch_ups_ ? far_sum_ / static_cast<double>(catch_ups_) : 0.0; }
  std::size_t catch_ups() const { return catch_ups_; }
  std::size_t rebuilds() const { return rebuilds_; }
  template <class Archive>
  void transfer(Archive& a) {
    a.label("active region");
    const std::size_t n = mark_.size(), tiers = tiers_.size();
    std::size_t stored = tiers;
    a(stored);
    if constexpr (Archive::reading)
      if (stored != tiers) a.fail("its active region has another number of far tiers");
    for (auto& tier : tiers_) {
      a.list(tier.set.particles), a.list(tier.set.links), a.list(tier.set.baths), a.list(tier.set.surfaces);
      a(tier.pending), a(tier.bound);
    }
    a.list(mark_), a.list(touched_flag_), a.list(hot_), a.list(touched_);
    a(built_), a(built_on_), a(built_at_.x()), a(built_at_.y()), a(steps_), a(size_sum_), a(updates_);
    a(catch_ups_), a(far_sum_), a(rebuilds_);
    if constexpr (Archive::reading)
      if (mark_.size() != n || touched_flag_.size() != n) a.fail("its active region belongs to another bed");
  }

 private:
  // One part of the network: its subset, its membership flags (build's scratch), its pending time and, for a far
  // tier, the smallest own bound at the build of the particles its subset holds (its core and their endpoints).
  struct Tier {
    thermal::Subset set;
    std::vector<std::uint8_t> in;
    double pending = 0.0, bound = 0.0;
  };
  // mark_: 0 not in a subset, 1 near core, 2 an endpoint only (of some part's links), 2 + t core of far tier t.
  static std::size_t tier_of(std::uint8_t mark) { return mark == 1 ? 0 : mark - 2u; }
  bool in_reach(std::uint32_t i, const io::Vec2& c, bool laser_on) const {
    return laser_on && p_.position[i].z() >= near_floor_ && (p_.position[i].head<2>() - c).norm() < near_reach_;
  }
  template <class Bound>
  void build(const io::Vec2& c, bool laser_on, const std::vector<std::uint32_t>& sources, Bound&& bound,
             double step_bound) {
    for (auto& tier : tiers_) {
      tier.set.particles.clear();
      tier.set.links.clear();
      tier.set.baths.clear();
      tier.set.surfaces.clear();
      tier.bound = std::numeric_limits<double>::infinity();
    }
    std::vector<std::uint32_t>& core = core_;
    core.clear();
    auto add_core = [&](std::uint32_t i) {
      if (mark_[i] == 1) return;
      mark_[i] = 1;
      core.push_back(i);
    };
    if (laser_on)
      grid_.for_columns(c.x(), c.y(), window_, [&](int ci, int cj) {
        for (auto i : grid_.at(ci, cj)) add_core(i);
      });
    for (auto i : hot_) add_core(i);
    for (auto i : sources) add_core(i);
    // The far tiers: no source, not within the reach a source can come into before the next rebuild (the beam's
    // reach and half the margin: a rebuild follows a quarter margin's move), and a bound of at least far_steps^t
    // steps.
    auto tier_by_bound = [&](double b) {
      std::size_t t = 0;
      for (double needs = far_steps_ * step_bound; t + 1 < tiers_.size() && b >= needs; needs *= far_steps_) ++t;
      return t;
    };
    if (tiers_.size() > 1) {
      std::vector<std::uint8_t>& source = tiers_[0].in;
      for (auto i : sources) source[i] = 1;
      for (auto i : core)
        if (!source[i] && !in_reach(i, c, laser_on))
          if (const std::size_t t = tier_by_bound(bound(i)); t > 0) mark_[i] = static_cast<std::uint8_t>(2 + t);
      for (auto i : sources) source[i] = 0;
    }
    auto add_to = [&](Tier& tier, std::uint32_t i) {
      if (tier.in[i]) return;
      tier.in[i] = 1;
      tier.set.particles.push_back(i);
    };
    for (const std::uint32_t i : core) {
      const std::size_t ti = tier_of(mark_[i]);
      Tier& tier = tiers_[ti];
      add_to(tier, i);
      for (std::uint32_t a = bn_.adj_start[i]; a < bn_.adj_start[i + 1]; ++a) {
        const std::uint32_t l = bn_.adj[a], j = bn_.adj_nb[a];
        const std::uint8_t mj = mark_[j];
        Tier* owner = &tier;
        if (mj == 1 || mj >= 3) {  // between two core particles: the lower tier's (from its end)
          const std::size_t tj = tier_of(mj);
          if (tj < ti) continue;
          if (tj == ti && j < i) continue;  // the same tier's: once, from its lower end
        } else {
          if (mj == 0) mark_[j] = 2;
          // To a particle outside the core: the tier its own bound allows, if lower (each tier's step is then
          // within the bound of every particle it updates).
          if (ti > 0)
            if (const std::size_t tj = tier_by_bound(bound(j)); tj < ti) {
              owner = &tiers_[tj];
              add_to(*owner, i);
            }
        }
        owner->set.links.push_back(l);
        add_to(*owner, j);
      }
      for (auto b : bn_.baths_of[i]) tier.set.baths.push_back(b);
      if (bn_.surface_index[i] >= 0) tier.set.surfaces.push_back(static_cast<std::uint32_t>(bn_.surface_index[i]));
    }
    // Endpoints only are not integrated against their baths or surfaces by a part that does not own them (no flux
    // except through the part's links), which is exact for their undisturbed state.
    // In memory order (the bed is bricked), so the integration walks the arrays forwards.
    for (auto& tier : tiers_) {
      for (auto i : tier.set.particles) tier.in[i] = 0;
      in_order(tier.set.particles, particle_bits_);
      in_order(tier.set.links, link_bits_);
      if (&tier != &tiers_[0])
        for (auto i : tier.set.particles) tier.bound = std::min(tier.bound, bound(i));
      if (tier.set.particles.empty()) tier.bound = 0.0;
    }
  }
  // Sorts distinct indices through a bitmap (`bits` all zero, and left so): O(size + range/64), where std::sort's
  // O(size log size) of a rebuild every 10 steps cost as much as the steps' conduction.
  static void in_order(std::vector<std::uint32_t>& v, std::vector<std::uint64_t>& bits) {
    if (v.empty()) return;
    std::uint32_t lo = v.front(), hi = v.front();
    for (const std::uint32_t x : v) {
      bits[x >> 6] |= std::uint64_t{1} << (x & 63u);
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
    v.clear();
    for (std::size_t w = lo >> 6; w <= (hi >> 6); ++w) {
      for (std::uint64_t b = bits[w]; b != 0; b &= b - 1)
        v.push_back(static_cast<std::uint32_t>(w * 64 + static_cast<std::size_t>(std::countr_zero(b))));
      bits[w] = 0;
    }
  }

  const thermal::BedNetwork& bn_;
  const Particles& p_;  // the positions the window is measured on
  double window_, near_reach_, margin_, threshold_, near_floor_;
  int rebuild_steps_, far_steps_;
  ColumnGrid grid_;
  std::vector<Tier> tiers_;  // 0: the near part; 1 …: the far tiers
  std::vector<std::uint8_t> mark_, touched_flag_;
  std::vector<std::uint64_t> particle_bits_, link_bits_;  // in_order's scratch
  std::vector<std::uint32_t> hot_, touched_, core_;
  bool built_ = false, built_on_ = false;
  io::Vec2 built_at_ = io::Vec2::Zero();
  int steps_ = 0;
  double size_sum_ = 0.0;
  std::size_t updates_ = 0;
  double far_sum_ = 0.0;
  std::size_t catch_ups_ = 0, rebuilds_ = 0;
};

// States, peaks and bonds. A particle at or above the liquidus is molten; a molten particle below the solidus is
// consolidated. When a particle melts, each of its contacts (not rattler links) whose other end is molten or dense
// (consolidated, substrate: the melt wets it) becomes a bond: a pipe in the network, recorded by id with its
// solidification temperature (the higher of the two temperatures at the first step both are below the solidus).
// A contact to cold powder stays a contact: the powder conducts through its contact until it melts itself.
class Consolidation {
 public:
  Consolidation(ScanResult& res, thermal::BedNetwork& bn, thermal::Solver& solver, HeatSource& source,
                const physics::MeltingRange& melt, const Particles& p0, double melt_anisotropy)
      : res_(res), bn_(bn), solver_(solver), source_(source), melt_(melt), p0_(p0), molten_(p0.size(), 0),
        run_peak_(p0.temperature), anisotropy_(melt_anisotropy) {
    Particles& p = res.bed.particles;
    for (std::size_t i = 0; i < p.size(); ++i) {
      p.peak_temperature[i] = std::max(p.peak_temperature[i], p.temperature[i]);  // a peak is at least the start
      molten_[i] = p.state[i] == State::molten;
      fused_ += p.state[i] == State::molten || p.state[i] == State::consolidated;
    }
    for (std::uint32_t i = 0; i < p.size(); ++i)
      if (molten_[i]) damp_vertical(i);
  }
  void update(std::uint32_t i, double T) {  // particle i, updated this step, at temperature T
    Particles& p = res_.bed.particles;
    // The peak over every layer is never below this run's (both start at or above the bed's temperature and take
    // the same maxima), so only a new run peak can be a new peak.
    if (T > run_peak_[i]) {
      run_peak_[i] = T;
      if (T > p.peak_temperature[i]) p.peak_temperature[i] = T;
    }
    if (T >= melt_.liquidus && !molten_[i]) {
      molten_[i] = 1;
      if (p.state[i] == State::powder) ++fused_;
      if (p.state[i] != State::substrate) p.state[i] = State::molten;
      transitions_.push_back(i);
      ++res_.melted;
    } else if (molten_[i] && T < melt_.solidus) {
      molten_[i] = 0;
      if (p.state[i] == State::molten) p.state[i] = State::consolidated;
      if (anisotropy_ > 1.0) solidified_.push_back(i);
    }
  }
  // After the states of a step: bonds of the particles that melted, and the bonds that solidified.
  void finish_step() {
    for (auto i : transitions_) {
      source_.melted(i);
      bond(i);
      damp_vertical(i);
    }
    transitions_.clear();
    for (auto i : solidified_) undamp(i);
    solidified_.clear();
    const auto& T = solver_.temperature();
    for (auto it = liquid_.begin(); it != liquid_.end();) {
      if (T[it->i] < melt_.solidus && T[it->j] < melt_.solidus) {
        res_.bed.bonds.solidification_temperature[it->index] = std::max(T[it->i], T[it->j]);
        it = liquid_.erase(it);
      } else {
        ++it;
      }
    }
  }
  std::size_t fused() const { return fused_; }
  const std::vector<double>& run_peak() const { return run_peak_; }
  // The states, peaks and bonds so far (the particles' and the result's too), between two steps.
  template <class Archive>
  void transfer(Archive& a) {
    a.label("consolidation");
    Particles& p = res_.bed.particles;
    const std::size_t n = p.size();
    a.list(molten_), a.list(run_peak_), a(fused_), a(res_.melted), a(res_.bonds_formed);
    a.list(liquid_, [&](LiquidBond& b) { a(b.i), a(b.j), a(b.index); });
    std::vector<std::pair<std::uint32_t, double>> damped(damped_.begin(), damped_.end());
    std::sort(damped.begin(), damped.end());
    a.list(damped, [&](std::pair<std::uint32_t, double>& d) { a(d.first), a(d.second); });
    if constexpr (Archive::reading) {
      damped_.clear();
      for (const auto& d : damped) {
        if (d.first >= bn_.network.links()) a.fail("a damped melt link out of range");
        damped_.emplace(d.first, d.second);
      }
    }
    a.list(p.state, [&](State& x) {
      auto u = static_cast<std::uint8_t>(x);
      a(u);
      if (u > static_cast<std::uint8_t>(State::substrate)) a.fail("a particle state out of range");
      x = static_cast<State>(u);
    });
    a.list(p.peak_temperature);
    auto& bonds = res_.bed.bonds;
    a.list(bonds.pairs, [&](std::array<std::int64_t, 2>& b) { a(b[0]), a(b[1]); });
    a.list(bonds.solidification_temperature);
    if constexpr (Archive::reading) {
      if (molten_.size() != n || run_peak_.size() != n || p.state.size() != n || p.peak_temperature.size() != n)
        a.fail("its particles are not the bed's");
      if (bonds.pairs.size() != bonds.solidification_temperature.size()) a.fail("its bonds are inconsistent");
      for (const auto& b : liquid_)
        if (b.i >= n || b.j >= n || b.index >= bonds.pairs.size()) a.fail("a liquid bond out of range");
    }
  }

 private:
  bool wets(std::uint32_t x) const {
    const State s = res_.bed.particles.state[x];
    return molten_[x] || s == State::consolidated || s == State::substrate;
  }
  void bond(std::uint32_t i) {
    auto& net = bn_.network;
    for (std::uint32_t a = bn_.adj_start[i]; a < bn_.adj_start[i + 1]; ++a) {
      const std::uint32_t l = bn_.adj[a];
      const std::uint32_t j = bn_.other(l, i);
      const auto kind = bn_.link_kind[l];
      if (kind == thermal::LinkKind::rattler || kind == thermal::LinkKind::substrate) continue;
      if (!wets(i) || !wets(j) || damped_.count(l)) continue;
      const double pipe = bn_.bond_geometry(p0_, i, j, bn_.link_length[l]);
      if (net.g[l] < pipe) {
        const double old = net.g[l];
        net.g[l] = pipe;
        solver_.link_changed(l, old);
      }
      bn_.link_kind[l] = thermal::LinkKind::pipe;
      const auto key = thermal::BedNetwork::bond_key(i, j);
      if (bn_.bonded.count(key)) continue;
      bn_.bonded.insert(key);
      const Particles& p = res_.bed.particles;
      res_.bed.bonds.pairs.push_back({p.id[i], p.id[j]});
      res_.bed.bonds.solidification_temperature.push_back(melt_.solidus);
      liquid_.push_back({i, j, res_.bed.bonds.pairs.size() - 1});
      ++res_.bonds_formed;
    }
  }

  // The melt anisotropy on the links of i whose other end is molten too (pipes and substrate links): g times
  // 1 − (1 − 1/γ) n_z², the link's own conductance kept to restore it when either end solidifies.
  void damp_vertical(std::uint32_t i) {
    if (!(anisotropy_ > 1.0) || !molten_[i]) return;
    auto& net = bn_.network;
    for (std::uint32_t a = bn_.adj_start[i]; a < bn_.adj_start[i + 1]; ++a) {
      const std::uint32_t l = bn_.adj[a];
      const std::uint32_t j = bn_.other(l, i);
      const auto kind = bn_.link_kind[l];
      if (!molten_[j] || damped_.count(l) ||
          (kind != thermal::LinkKind::pipe && kind != thermal::LinkKind::substrate))
        continue;
      const double nz = std::clamp((p0_.position[j].z() - p0_.position[i].z()) / bn_.link_length[l], -1.0, 1.0);
      const double old = net.g[l];
      damped_.emplace(l, old);
      net.g[l] = old * (1.0 - (1.0 - 1.0 / anisotropy_) * nz * nz);
      solver_.link_changed(l, old);
    }
  }
  void undamp(std::uint32_t i) {
    auto& net = bn_.network;
    for (std::uint32_t a = bn_.adj_start[i]; a < bn_.adj_start[i + 1]; ++a) {
      const std::uint32_t l = bn_.adj[a];
      const auto it = damped_.find(l);
      if (it == damped_.end()) continue;
      const double old = net.g[l];
      net.g[l] = it->second;
      solver_.link_changed(l, old);
      damped_.erase(it);
    }
  }

  struct LiquidBond {
    std::uint32_t i, j;
    std::size_t index;  // in res.bed.bonds
  };
  ScanResult& res_;
  thermal::BedNetwork& bn_;
  thermal::Solver& solver_;
  HeatSource& source_;
  physics::MeltingRange melt_;
  const Particles& p0_;
  std::vector<std::uint8_t> molten_;
  std::vector<double> run_peak_;  // this run's peak (peak_temperature also carries earlier layers')
  std::vector<std::uint32_t> transitions_, solidified_;
  std::vector<LiquidBond> liquid_;
  std::size_t fused_ = 0;
  double anisotropy_ = 1.0;
  std::unordered_map<std::uint32_t, double> damped_;  // melt links whose conductance the anisotropy lowered: its own
};

// Per-track measures (melt_pool.hpp): each exposure segment at least `min_length` long is a track; the peak
// temperature of every particle updated from its start until the next track starts (or the run ends) gives its
// cross-sections; the instantaneous pool length is sampled while the beam is in the track's second half.
class TrackRecorder {
 public:
  TrackRecorder(const std::vector<Segment>& segs, double min_length, const Particles& p, double z_ref, double cell,
                double melt)
      : segs_(segs), p_(p), z_ref_(z_ref), cell_(cell), melt_(melt), peak_(p.size(), 0.0), seen_(p.size(), 0),
        dense_(p.size(), 0) {
    for (std::size_t s = 0; s < segs.size(); ++s)
      if (segs[s].expose && segs[s].power > 0.0 && (segs[s].to - segs[s].from).norm() >= min_length)
        track_of_.emplace_back(s);
    for (std::size_t i = 0; i < p.size(); ++i) {
      const bool on_plane = std::abs(p.position[i].z() - p.radius[i] - z_ref) <= 0.5 * cell;
      dense_[i] = p.state[i] != State::powder ? 1 : on_plane ? 2 : 0;
      if (dense_[i] == 1) z_bottom_ = std::min(z_bottom_, p.position[i].z());
    }
  }
  // The beam is in segment `seg`: starts a new track (closing the previous one) when seg is a track.
  void at_segment(std::size_t seg, std::vector<TrackMeasure>& out) {
    if (next_ < track_of_.size() && seg >= track_of_[next_]) {
      close(out);
      current_ = static_cast<std::int64_t>(track_of_[next_]);
      ++next_;
      lengths_.clear();
    }
  }
  bool recording() const { return current_ >= 0; }
  // Particle i, updated this step at temperature T, while recording().
  void record(std::uint32_t i, double T) {
    if (!seen_[i]) {
      seen_[i] = 1;
      list_.push_back(i);
      peak_[i] = T;
    } else if (T > peak_[i]) {
      peak_[i] = T;
    }
  }
  void pool_length(const io::Vec2& beam, double length, std::size_t seg) {
    if (current_ < 0 || seg != static_cast<std::size_t>(current_)) return;
    const Segment& s = segs_[seg];
    const double L = (s.to - s.from).norm();
    const double u = (beam - s.from).dot(s.to - s.from) / (L * L);
    if (u >= 0.5 && u <= 1.0 && length > 0.0) lengths_.push_back(length);
  }
  void close(std::vector<TrackMeasure>& out) {
    if (current_ < 0) return;
    const Segment& s = segs_[static_cast<std::size_t>(current_)];
    const auto sec = track_section(p_, list_, peak_, dense_, {s.from, s.to, z_ref_, cell_, z_bottom_}, melt_);
    TrackMeasure m;
    m.from = s.from;
    m.to = s.to;
    m.width = sec.width;
    m.depth = sec.depth;
    m.sections = sec.sections;
    m.depth_reaches_bottom = sec.depth_reaches_bottom;
    m.length = median(lengths_);
    m.length_samples = lengths_.size();
    out.push_back(m);
    for (auto i : list_) seen_[i] = 0;
    list_.clear();
    current_ = -1;
  }
  template <class Archive>
  void transfer(Archive& a) {
    a.label("tracks");
    const std::size_t n = seen_.size();
    a(next_), a(current_), a.list(peak_), a.list(lengths_), a.list(seen_), a.list(list_);
    if constexpr (Archive::reading)
      if (seen_.size() != n || peak_.size() != n || next_ > track_of_.size() ||
          current_ >= static_cast<std::int64_t>(segs_.size()))
        a.fail("its track recorder belongs to another scan");
  }

 private:
  const std::vector<Segment>& segs_;
  const Particles& p_;
  double z_ref_, cell_, melt_;
  double z_bottom_ = std::numeric_limits<double>::infinity();  // the lowest dense particle centre
  std::vector<std::size_t> track_of_;
  std::size_t next_ = 0;
  std::int64_t current_ = -1;
  std::vector<double> peak_, lengths_;
  std::vector<std::uint8_t> seen_, dense_;
  std::vector<std::uint32_t> list_;
};

// Running mean and variance (Welford).
struct Scatter {
  double n = 0, mean = 0, m2 = 0;
  void add(double x) {
    n += 1;
    const double d = x - mean;
    mean += d / n;
    m2 += d * (x - mean);
  }
  double relative_std() const { return n > 1 && mean != 0.0 ? std::sqrt(m2 / (n - 1)) / std::abs(mean) : 0.0; }
  template <class Archive>
  void transfer(Archive& a) {
    a(n), a(mean), a(m2);
  }
};

// What bonding and the melt's collapse change in the network: conductances, link kinds, the bonded pairs, the
// exposed surface.
template <class Archive>
void transfer_network(Archive& a, thermal::BedNetwork& bn) {
  a.label("network");
  auto& net = bn.network;
  const std::size_t links = net.g.size(), particles = bn.surface_index.size(), columns = bn.exposed.size();
  a.list(net.g);
  a.list(bn.link_kind, [&](thermal::LinkKind& k) {
    auto u = static_cast<std::uint8_t>(k);
    a(u);
    if (u > static_cast<std::uint8_t>(thermal::LinkKind::pipe)) a.fail("a link kind out of range");
    k = static_cast<thermal::LinkKind>(u);
  });
  std::vector<std::uint64_t> bonded(bn.bonded.begin(), bn.bonded.end());
  std::sort(bonded.begin(), bonded.end());
  a.list(bonded);
  if constexpr (Archive::reading) bn.bonded = {bonded.begin(), bonded.end()};
  a.list(bn.exposed), a.list(bn.surface_index), a.list(net.surface_particle), a.list(net.surface_area);
  if constexpr (Archive::reading) {
    if (net.g.size() != links || bn.link_kind.size() != links || bn.surface_index.size() != particles ||
        bn.exposed.size() != columns || net.surface_particle.size() != net.surface_area.size())
      a.fail("its network belongs to another bed");
    for (auto i : net.surface_particle)
      if (i >= particles) a.fail("a surface particle out of range");
  }
}

thermal::SolverOptions solver_options(const ScanOptions& o, const ScanMaterial& m, std::vector<std::string>& warn) {
  thermal::SolverOptions so;
  so.surface = physics::vapour_model(m.vaporisation_heat, m.molar_mass, m.boiling);
  so.latent = o.latent;
  so.scheme = o.scheme;
  so.safety = o.safety;
  so.cg_tolerance = o.cg_tolerance;
  so.solve_temperature_error = o.solve_temperature_error;
  so.iteration_tolerance = o.iteration_tolerance;
  so.threads = o.threads;
  so.local_bound = o.local_bound;
  so.surface.emissivity = o.radiation ? m.emissivity : 0.0;
  so.surface.ambient_temperature = o.ambient_temperature;
  so.surface.evaporation = o.evaporation && m.vaporisation_heat > 0.0 && m.molar_mass > 0.0 && m.boiling > 0.0;
  if (o.evaporation && !so.surface.evaporation)
    warn.push_back("material '" + m.name + "' has no vaporisation data (thermal.vaporisation_heat, molar_mass): "
                   "evaporation is off");
  return so;
}

}  // namespace

// The bed with its particles in bricks of 4 d50 × 4 d50 columns (x, y), each brick by height: the particles
// near the beam are then close in memory, so an active region's working set stays in cache as the bed grows.
// Particles are identified by id, so the order of the output is free.
io::StageFile bricked(const io::StageFile& in) {
  const Particles& p = in.particles;
  if (p.size() < 2) return in;
  std::vector<double> d(p.radius);
  auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
  std::nth_element(d.begin(), mid, d.end());
  const double brick = 8.0 * *mid;
  Vec3 lo = p.position[0];
  for (const auto& x : p.position) lo = lo.cwiseMin(x);
  std::vector<std::array<std::int64_t, 3>> key(p.size());
  for (std::size_t i = 0; i < p.size(); ++i)
    key[i] = {static_cast<std::int64_t>((p.position[i].x() - lo.x()) / brick),
              static_cast<std::int64_t>((p.position[i].y() - lo.y()) / brick),
              static_cast<std::int64_t>(i)};
  std::vector<std::size_t> order(p.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (key[a][0] != key[b][0]) return key[a][0] < key[b][0];
    if (key[a][1] != key[b][1]) return key[a][1] < key[b][1];
    return p.position[a].z() < p.position[b].z();
  });
  io::StageFile out = in;
  out.particles.keep(order);
  return out;
}

// What bounds a step's length besides the options and the beam (step_length).
struct StepBounds {
  double explicit_bound = 0.0;       // s, the solver's stability bound now
  double table_bound = 0.0;          // s, the table bound (the local bound's steps are at least this)
  double source_heating_rate = 0.0;  // K/s, the fastest source heating of the last step (the local bound's cap)
  double cooling_step = 0.0;         // s, the implicit cooling's next step (laser off)
  bool cap_heating = false;          // explicit_bound may exceed the bed's table bound: cap the source heating
};

// The step's length at time t: the explicit scheme's bound, or the implicit scheme's multiples of it (with the laser
// off, the cooling's own steps, CoolingSteps); while exposing, short enough to resolve the beam's passage
// (source_resolution R/v) and the heating under it (0.3 source_resolution R²/α, which also bounds a dwell's implicit
// steps). The local bound's steps are long where the bed is cold, and the active region's where the bed's smallest
// bound lies outside it: beyond the table bound's (the validated steps) a step also heats no particle by more than
// source_heating_per_step from its source (the last step's rates; the beam moves little in a step). Never past the segment's end (a sliver left is split over two steps) or the run's.
double step_length(const ScanOptions& o, const Segment* s, double t, double seg_end, double t_end, double R,
                   double spot_diffusion_time, const StepBounds& b) {
  const bool exposing = s && s->power > 0.0;
  const double resolve =
      exposing ? o.source_resolution * std::min(s->speed > 0.0 ? R / s->speed : 1e300, 0.3 * spot_diffusion_time)
               : 1e300;
  double dt_max;
  if (o.scheme == thermal::Scheme::explicit_euler) {
    dt_max = o.time_step > 0.0 ? o.time_step : std::min(b.explicit_bound, resolve);
    if (b.cap_heating && o.time_step <= 0.0 && b.source_heating_rate > 0.0)
      dt_max = std::min(dt_max, std::max(b.table_bound, o.source_heating_per_step / b.source_heating_rate));
  } else if (o.time_step > 0.0) {
    dt_max = o.time_step;
  } else {
    dt_max = o.laser_off ? b.cooling_step
             : exposing  ? std::min(resolve, 50.0 * b.explicit_bound)
                         : 200.0 * b.explicit_bound;
  }
  double dt = std::min(dt_max, seg_end - t);
  if (const double rest = seg_end - t - dt; rest > 0.0 && rest < 1e-3 * dt) dt = 0.5 * (seg_end - t);
  if (t + dt > t_end) dt = t_end - t;
  return dt;
}

// The run's limits the report warns of: the property fits exceeded, the pool at the bed's bottom, implicit steps
// unconverged, a layer packed denser than the source model takes, an energy ledger that does not close.
void warn_of_limits(ScanResult& res, const thermal::BedNetwork& bn, const ScanMaterial& material) {
  if (res.max_temperature > res.property_limit)
    res.warnings.push_back("the maximum temperature " + fmt(res.max_temperature) + " K lies above the range of the '" +
                           material.name + "' property fits (" + fmt(res.property_limit) +
                           " K): the fits' k and c were held at their values there (k times the melt's factors)");
  if (res.implicit.unconverged_steps > 0)
    res.warnings.push_back(std::to_string(res.implicit.unconverged_steps) + " of " +
                           std::to_string(res.implicit.steps) +
                           " implicit steps used up their enthalpy passes unconverged (the last pass still moved a "
                           "temperature by " +
                           fmt(res.implicit.worst_unconverged_change) + " K): shorten the steps");
  if (res.track_median.depth_reaches_bottom)
    res.warnings.push_back("a track's fused zone reaches the bottom of the bed: its depth is a lower bound");
  if (res.ledger.relative_error() > 1e-6)
    res.warnings.push_back("the energy ledger does not close: conservation error " + fmt(res.ledger.conservation_error()) +
                           ", source error " + fmt(res.ledger.source_error()));
  if (bn.measured_solid_fraction > thermal::BedNetwork::max_solid_fraction)
    res.warnings.push_back("the powder layer's particles fill " + fmt(bn.measured_solid_fraction) +
                           " of its volume (area x thickness " + fmt(bn.layer_thickness) +
                           " m): the source model took " + fmt(thermal::BedNetwork::max_solid_fraction) +
                           "; check the bed's layer thickness");
}

namespace {

// The heat source's options: the scan's, else the material's.
HeatSourceOptions heat_source_options(const ScanOptions& o, const ScanMaterial& material) {
  HeatSourceOptions hso;
  hso.model = o.source;
  hso.radius = o.spot_radius;
  hso.dense_absorptivity = o.absorptivity ? *o.absorptivity : material.absorptivity;
  hso.powder_absorptivity = o.powder_absorptivity ? *o.powder_absorptivity : -1.0;
  hso.reflectivity = o.reflectivity ? *o.reflectivity : material.powder_reflectivity;
  hso.extinction = o.extinction ? *o.extinction : 0.0;
  hso.collapse_melt = o.collapse_melt;
  hso.capture_reflection = o.capture_reflection;
  return hso;
}

// The particle nearest each point.
std::vector<std::size_t> nearest_particles(const Particles& p, const std::vector<Vec3>& points) {
  std::vector<std::size_t> out;
  for (const auto& pt : points) {
    std::size_t best = 0;
    double bd = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < p.size(); ++i)
      if (const double dd = (p.position[i] - pt).squaredNorm(); dd < bd) {
        bd = dd;
        best = i;
      }
    out.push_back(best);
  }
  return out;
}

// The scan's time series, the stage file's observables (H5MD /observables/<name>).
struct ScanSeries {
  io::Observable tmax, probe, pool, energy, laser, fused;
  explicit ScanSeries(std::size_t probes) {
    fused.unit = "1";  // particles deposited as powder that are now molten or consolidated
    tmax.unit = "K";
    probe.unit = "K";
    probe.columns = std::max<std::size_t>(1, probes);
    pool.unit = "m";
    pool.columns = 3;
    energy.unit = "J";
    energy.columns = 9;
    laser.unit = "m";
    laser.columns = 3;  // x, y, power (W)
  }
  std::array<io::Observable*, 6> all() { return {&tmax, &probe, &pool, &energy, &laser, &fused}; }
  void store(std::map<std::string, io::Observable>& obs, bool with_probes) const {
    obs["max_temperature"] = tmax;
    if (with_probes) obs["probe_temperature"] = probe;
    obs["melt_pool_size"] = pool;
    obs["energy_ledger"] = energy;
    obs["laser"] = laser;
    obs["fused_particles"] = fused;
  }
};

// The medians of the tracks' width, depth and length, their sections and samples summed.
TrackMeasure track_medians(const std::vector<TrackMeasure>& tracks) {
  TrackMeasure m;
  if (tracks.empty()) return m;
  std::vector<double> w, d, l;
  for (const auto& tr : tracks) {
    w.push_back(tr.width);
    d.push_back(tr.depth);
    l.push_back(tr.length);
    m.depth_reaches_bottom = m.depth_reaches_bottom || tr.depth_reaches_bottom;
    m.sections += tr.sections;
    m.length_samples += tr.length_samples;
  }
  m.width = median(w);
  m.depth = median(d);
  m.length = median(l);
  return m;
}

}  // namespace

ScanResult scan(const io::StageFile& bed_in, const io::LaserPath& path, const ScanMaterial& material,
                const ScanOptions& o) {
  // --- the bed, the layer's path and their checks
  const io::StageFile bed = bricked(bed_in);
  check_bed(bed, o);
  const Particles& p0 = bed.particles;
  const std::size_t n = p0.size();
  const io::LaserLayer layer = layer_to_scan(bed, path, o);
  double exposed_length = 0.0;
  const auto segs = timeline(layer, o, exposed_length);
  if (segs.empty()) throw Error("layer " + std::to_string(layer.index) + " of the scan path has no moves");
  Vec3 blo, bhi;
  thermal::bed_domain(bed, blo, bhi);
  check_path_inside(segs, blo, bhi, layer.index);

  // --- the conduction network (lib/stages/thermal.cpp), the heat source, the solver
  thermal::BedNetworkOptions bo;
  bo.contact_radius_ratio = o.contact_radius_ratio;
  bo.neighbour_gap = o.neighbour_gap;
  bo.density = material.density;
  bo.faces = o.faces;
  thermal::BedNetwork bn = thermal::build_bed_network(bed, bo);
  const double R = o.spot_radius;
  const HeatSourceOptions hso = heat_source_options(o, material);
  HeatSource source(p0, bn, hso);

  ScanResult res;
  res.bed = bed;
  res.bed.stage = o.laser_off ? "cool" : "scan";
  thermal::Solver solver(bn.network, material.properties, p0.temperature, solver_options(o, material, res.warnings));
  const auto& melt = material.properties.melt();
  res.links = bn.network.links();
  if (o.lump.cell > 0.0) {
    if (!o.laser_off || o.scheme != thermal::Scheme::implicit_euler)
      throw UsageError("the far field is lumped in an implicit cooling only (lpbf-cool --scheme implicit)");
    const thermal::Lumping lumping = lump_far_field(bed, bn, o.lump);
    solver.set_lumping(lumping);
    res.lumped_groups = lumping.groups;
    res.lumped_particles = lumped_particles(lumping);
  }
  res.porosity = source.porosity();
  res.extinction = source.extinction();
  res.optical_thickness = source.optical_thickness();
  res.absorptance_model = source.absorptance();
  res.substrate_share_model = source.substrate_share();
  res.dense_absorptivity = hso.dense_absorptivity;
  res.scanned_length = exposed_length;
  res.property_limit = material.property_limit;
  res.reference_plane = bed.layer.top - bed.layer.thickness;
  res.probe_particles = nearest_particles(p0, o.probes);

  Consolidation consolidation(res, bn, solver, source, melt, p0, material.melt_anisotropy);
  const double track_cell = bn.substrate_spacing > 0.0 ? bn.substrate_spacing : bn.d50;
  TrackRecorder tracks(segs, o.min_track_length > 0.0 ? o.min_track_length : 2.0 * R, p0, res.reference_plane,
                       track_cell, melt.liquidus);
  const auto& props = material.properties;
  const double spot_diffusion_time = R * R * material.density * props.c_min / props.k_max;  // R²/α, fastest α
  std::optional<ActiveRegion> active;  // only when asked for: its grid holds every particle
  if (o.active_region)
  {
    const double margin = o.active_margin > 0.0 ? o.active_margin : 2.0 * R + 3.0 * bn.d50;
    // The source's particles lie in the layer, or on a dense top no deeper than its substrate reach (HeatSource).
    const double source_floor = source.substrate_reach() - margin;
    active.emplace(bn, p0, source.reach(), margin, o.active_threshold,
                   o.active_depth > 0.0 ? res.reference_plane - o.active_depth
                                        : -std::numeric_limits<double>::infinity(),
                   source_floor, o.active_rebuild_steps, o.active_far_steps, o.active_far_tiers);
  }
  std::vector<double> Q(n, 0.0);
  std::vector<std::uint32_t> receivers;
  std::vector<std::uint8_t> pool_mark(n, 0);

  // --- observables
  ScanSeries series(o.probes.size());
  EnergyLedger& led = res.ledger;
  io::Vec2 last_dir(1.0, 0.0);
  std::size_t seg = 0;
  // The connected pool under the beam (the particles that received power this step seed it).
  auto pool_now = [&]() {
    const auto pool = connected_pool(receivers, solver.temperature(), melt.liquidus, bn.adj_start, bn.adj,
                                     bn.network.li, bn.network.lj, pool_mark);
    return pool_extent(p0, pool, last_dir, res.reference_plane);
  };
  auto observe = [&](double time, const io::Vec2& c, double P) {
    double tm = 0.0;
    if (active)
      for (auto i : active->subset().particles) tm = std::max(tm, solver.temperature()[i]);
    else
      for (double T : solver.temperature()) tm = std::max(tm, T);
    const PoolSize mp = pool_now();
    tracks.pool_length(c, mp.length, seg);
    res.final_melt_pool_length = mp.length;
    res.final_melt_pool_width = mp.width;
    res.final_melt_pool_depth = mp.depth;
    res.melt_pool_length = std::max(res.melt_pool_length, mp.length);
    res.melt_pool_width = std::max(res.melt_pool_width, mp.width);
    res.melt_pool_depth = std::max(res.melt_pool_depth, mp.depth);
    const auto step = static_cast<std::int64_t>(res.steps);
    auto push = [&](io::Observable& ob, std::initializer_list<double> v) {
      ob.step.push_back(step);
      ob.time.push_back(time);
      ob.value.insert(ob.value.end(), v);
    };
    push(series.tmax, {tm});
    series.probe.step.push_back(step);
    series.probe.time.push_back(time);
    if (o.probes.empty()) series.probe.value.push_back(0.0);
    for (auto i : res.probe_particles) series.probe.value.push_back(solver.temperature()[i]);
    push(series.pool, {mp.length, mp.width, mp.depth});
    const double stored = active ? solver.stored_energy(active->touched()) : solver.stored_energy();
    const double latent = active ? solver.stored_latent_energy(active->touched()) : solver.stored_latent_energy();
    push(series.energy, {led.delivered, led.absorbed_powder, led.absorbed_substrate, stored - latent, latent,
                     solver.boundary_loss(), led.absorbed_dense, solver.radiation_loss(), solver.evaporation_loss()});
    push(series.laser, {c.x(), c.y(), P});
    push(series.fused, {static_cast<double>(consolidation.fused())});
  };
  auto fill_bed = [&]() {
    for (std::size_t i = 0; i < n; ++i) res.bed.particles.temperature[i] = solver.temperature()[i];
  };

  // --- the time loop
  const double t_path = segs.back().t1;
  const double t_end = t_path + o.cool_time;
  res.scan_time = t_path;
  const double observe_dt = o.observe_every > 0.0 ? o.observe_every : t_end / 400.0;
  double next_observe = observe_dt, next_snapshot = o.snapshot_every > 0.0 ? 0.0 : 1e300, next_progress = 0.0;
  std::size_t snapshot_index = 0;
  const auto wall0 = std::chrono::steady_clock::now();
  double t = 0.0, t_stop = 0.0;
  Scatter scatter;
  observe(0.0, segs.front().from, 0.0);
  // Cooling: implicit steps start at 50 explicit bounds, capped at 1/50 of the dwell (CoolingSteps).
  CoolingSteps cooling(50.0 * solver.stable_time_step(), std::max(50.0 * solver.stable_time_step(), t_end / 50.0), o);
  std::vector<double> before;
  double source_heating_rate = 0.0;
  // The explicit bound over the active subset (0: none yet), with the active region and the table bound.
  const bool bound_by_subset = active && o.scheme == thermal::Scheme::explicit_euler && !o.local_bound &&
                               o.time_step <= 0.0;
  double subset_bound = 0.0;
  const bool cap_heating = o.local_bound || bound_by_subset;
  std::vector<std::uint32_t> all_indices;
  if (!active) {
    all_indices.resize(n);
    for (std::size_t i = 0; i < n; ++i) all_indices[i] = static_cast<std::uint32_t>(i);
  }
  // States, bonds and track peaks of the particles a step just updated.
  auto check_updated = [&](const std::vector<std::uint32_t>& updated) {
    const auto& T_now = solver.temperature();
    const bool recording = tracks.recording();
    for (auto i : updated) {
      consolidation.update(i, T_now[i]);
      if (recording) tracks.record(i, T_now[i]);
    }
    consolidation.finish_step();
  };
  // The far part of the active region over its pending time (in pieces no longer than its particles' bound), then
  // its particles' states and track peaks.
  auto far_catch_up = [&](bool all, double dt) {
    active->catch_up(all, dt, [&](double pending, const thermal::Subset& tier) {
      res.far_steps_taken += static_cast<std::size_t>(solver.step_far(pending, tier));
      check_updated(tier.particles);
    });
  };
  // Checkpoint and resume: the loop's whole state between two steps (each part's own transfer); what is not in it
  // is made again from the same inputs, as above.
  auto transfer_state = [&](auto& a) {
    a.label("lpbf-scan loop");
    a(t), a(t_stop), a(seg), a(last_dir.x()), a(last_dir.y()), a(source_heating_rate), a(subset_bound);
    a(next_observe), a(next_snapshot), a(next_progress), a(snapshot_index);
    solver.transfer(a);
    transfer_network(a, bn);
    source.transfer(a);
    consolidation.transfer(a);
    tracks.transfer(a);
    if (active) active->transfer(a);
    cooling.transfer(a);
    scatter.transfer(a);
    led.transfer(a);
    a(res.steps), a(res.time_step), a(res.powder_share), a(res.far_steps_taken);
    a(res.melt_pool_length), a(res.melt_pool_width), a(res.melt_pool_depth);
    a(res.final_melt_pool_length), a(res.final_melt_pool_width), a(res.final_melt_pool_depth);
    a.list(res.tracks, [&](TrackMeasure& m) {
      a(m.from.x()), a(m.from.y()), a(m.to.x()), a(m.to.y()), a(m.width), a(m.depth), a(m.length);
      a(m.sections), a(m.length_samples), a(m.depth_reaches_bottom);
    });
    for (io::Observable* ob : series.all())
      a.list(ob->step), a.list(ob->time), a.list(ob->value);
  };
  // The step, the source and the active subset. With the active region the explicit bound is the subset's (only
  // its particles are integrated): the last step's to start with, and when the subset this step needs holds a
  // particle with a smaller one, the step is sized again to it (the beam's position and source with it).
  auto size_step = [&](const Segment* s, double seg_end, bool exposing, double P) {
    double dt = 0.0;
    io::Vec2 c;
    StepAbsorption absorbed;
    for (double bound = subset_bound ? subset_bound : solver.stable_time_step();;) {
      dt = step_length(o, s, t, seg_end, t_end, R, spot_diffusion_time,
                       {bound, solver.table_time_step(), source_heating_rate, cooling.next(), cap_heating});
      c = s ? s->at(t + 0.5 * dt) : segs.back().to;
      for (auto i : receivers) Q[i] = 0.0;
      receivers.clear();
      absorbed = source.deposit(c, P, Q, receivers);
      if (active) {
        if (active->pending() > 0.0 && active->due(c, exposing, receivers)) far_catch_up(true, 0.0);
        active->update(c, exposing, solver.temperature(), p0.temperature, receivers,
                       [&](std::uint32_t i) { return solver.particle_time_step(i); }, bound);
      }
      if (!bound_by_subset) {
        // The far part's catch-up above moved its particles, which can lower the local bound: sized again to it.
        const double now = solver.stable_time_step();
        if (dt <= now * (1.0 + 1e-12) || !(now < bound)) break;
        bound = now;
        continue;
      }
      subset_bound = solver.stable_time_step(active->subset());
      if (dt <= subset_bound * (1.0 + 1e-12) || !(subset_bound < bound)) break;
      bound = subset_bound;
    }
    return std::tuple{dt, c, absorbed};
  };
  if (!o.checkpoint.resume.empty()) {
    bytes::Reader r(o.checkpoint.resume, o.laser_off ? "cooling checkpoint" : "scan checkpoint");
    transfer_state(r);
    r.expect_end();
    if (seg > segs.size()) r.fail("its state does not fit this scan path");
  }
  while (t < t_end * (1.0 - 1e-12)) {
    if (const int signal = interrupt::received(); signal != 0) {  // between two steps: hand the state over, stop
      if (o.checkpoint.save) {
        bytes::Writer w;
        transfer_state(w);
        o.checkpoint.save(w.take(), "step " + std::to_string(res.steps) + " (t = " + fmt(t) + " s of " +
                                        fmt(t_end) + " s)");
      }
      throw Interrupted(signal);
    }
    while (seg < segs.size() && segs[seg].t1 <= t * (1.0 + 1e-12) + 1e-18) ++seg;
    const Segment* s = seg < segs.size() ? &segs[seg] : nullptr;
    if (s) tracks.at_segment(seg, res.tracks);
    const double seg_end = s ? s->t1 : t_end;
    const bool exposing = s && s->power > 0.0;
    const double P = s ? s->power : 0.0;
    if (s && s->expose && (s->to - s->from).norm() > 0.0) last_dir = (s->to - s->from).normalized();

    const auto [dt, c, absorbed] = size_step(s, seg_end, exposing, P);
    if (exposing) res.time_step = std::max(res.time_step, dt);
    if (active) active->stepped(dt);
    if (cap_heating) {
      source_heating_rate = 0.0;  // K/s, the fastest source heating of this step
      for (auto i : receivers)
        source_heating_rate = std::max(source_heating_rate, Q[i] / (bn.network.heat_mass[i] *
                                                                    material.properties.specific_heat(solver.temperature()[i])));
    }
    if (exposing && absorbed.delivered > 0.0) scatter.add(absorbed.absorbed() / absorbed.delivered);

    // Conduction.
    if (o.laser_off) before = solver.temperature();
    const double integrated_before = solver.source_energy();
    solver.step(dt, Q, active ? &active->subset() : nullptr);
    led.integrated += solver.source_energy() - integrated_before;
    led.delivered += absorbed.delivered * dt;
    led.absorbed_powder += absorbed.powder * dt;
    led.absorbed_substrate += absorbed.substrate * dt;
    led.absorbed_dense += absorbed.dense * dt;
    led.captured_reflection += absorbed.captured * dt;
    res.powder_share += absorbed.powder_share * absorbed.delivered * dt;
    t += dt;
    ++res.steps;
    if (o.laser_off)
      if (const auto crossed = cooling.after_step(t, dt, before, solver.temperature())) {
        res.reached_stop_temperature = true;
        t_stop = t;
        res.time_to_stop_temperature = *crossed;
      }

    // States, bonds, track peaks.
    check_updated(active ? active->subset().particles : all_indices);
    // The far tiers whose pending time would pass their bound at the next step of this length.
    if (active && active->pending() > 0.0) far_catch_up(false, dt);

    if (t >= next_observe * (1.0 - 1e-9) || t >= t_end * (1.0 - 1e-12) || res.reached_stop_temperature) {
      observe(t, c, P);
      next_observe += observe_dt;
    }
    if (t >= next_snapshot * (1.0 - 1e-9) && o.on_snapshot) {
      fill_bed();
      Snapshot snap{t, snapshot_index++, &res.bed};
      o.on_snapshot(snap);
      next_snapshot += o.snapshot_every;
    }
    if (o.progress && t >= next_progress) {
      o.progress(t, t_end);
      next_progress = t + 0.01 * t_end;
    }
    if (res.reached_stop_temperature) break;
  }
  if (active && active->pending() > 0.0) far_catch_up(true, 0.0);
  tracks.close(res.tracks);
  res.simulated_time = t_stop > 0.0 ? t_stop : t;
  res.integration_wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  res.implicit = solver.implicit_work();
  res.implicit_unknowns = solver.implicit_unknowns();
  if (o.progress) o.progress(t_end, t_end);

  // --- the result
  fill_bed();
  for (double T : consolidation.run_peak()) res.max_temperature = std::max(res.max_temperature, T);
  const double stored = solver.stored_energy(), latent = solver.stored_latent_energy();
  led.stored_sensible = stored - latent;
  led.stored_latent = latent;
  led.boundary_loss = solver.boundary_loss();
  led.radiation = solver.radiation_loss();
  led.evaporation = solver.evaporation_loss();
  if (led.delivered > 0.0) res.powder_share /= led.delivered;
  res.absorbed_power_scatter = scatter.relative_std();
  res.mean_active_particles = active ? active->mean_size() : static_cast<double>(n);
  res.mean_far_particles = active ? active->mean_far_size() : 0.0;
  res.far_catch_ups = active ? active->catch_ups() : 0;
  res.active_rebuilds = active ? active->rebuilds() : 0;
  res.track_median = track_medians(res.tracks);
  warn_of_limits(res, bn, material);
  series.store(res.bed.observables, !o.probes.empty());
  return res;
}

}  // namespace lpbf::stages
