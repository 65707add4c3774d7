// Stage "stress" (see stress.hpp): the body, its calibration, the state carried from the previous layer, the
// thermal load in increments, the release, the outputs.
#include "stages/stress.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <numeric>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "core/atomic_file.hpp"
#include "core/bytes.hpp"
#include "core/error.hpp"
#include "particles/neighbours.hpp"
#include "stages/deposit.hpp"

namespace lpbf::stages {
namespace {

constexpr double pi = std::numbers::pi;
constexpr int calibration_version = 2;  // bump when the model or the calibration procedure changes

std::uint64_t pair_key(std::int64_t a, std::int64_t b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) ^ static_cast<std::uint64_t>(b) ^
         (static_cast<std::uint64_t>(a) >> 32) * 0x9E3779B97F4A7C15ull;
}

double sphere_volume(double r) { return 4.0 / 3.0 * pi * r * r * r; }

PeriodicBox periodic_box(const io::Box& b) {
  PeriodicBox box;
  box.lo = b.lo;
  box.hi = b.hi;
  box.periodic = b.periodic;
  return box;
}

// The body: which particles of the bed, and its bonds (body indices).
struct Pick {
  std::vector<std::uint32_t> index;  // bed index of each body particle
  std::vector<std::array<std::uint32_t, 2>> bonds;
  std::size_t recorded_bonds = 0;
  std::vector<double> bond_temperature;  // per body particle: highest solidification temperature of its bonds (0: none)
  std::vector<std::int32_t> piece;       // connected piece of each body particle (after keep_rigid)
  std::int32_t pieces = 0;
};

Pick pick_body(const io::StageFile& bed, double margin) {
  const Particles& p = bed.particles;
  const std::size_t n = p.size();
  std::unordered_map<std::int64_t, std::uint32_t> index_of;
  index_of.reserve(n);
  for (std::size_t i = 0; i < n; ++i) index_of[p.id[i]] = static_cast<std::uint32_t>(i);
  std::vector<std::uint8_t> in(n, 0);
  std::vector<double> bond_T(n, 0.0);
  std::vector<std::array<std::uint32_t, 2>> recorded;
  for (std::size_t b = 0; b < bed.bonds.pairs.size(); ++b) {
    const auto a = index_of.find(bed.bonds.pairs[b][0]), c = index_of.find(bed.bonds.pairs[b][1]);
    if (a == index_of.end() || c == index_of.end())
      throw Error("bond between particles " + std::to_string(bed.bonds.pairs[b][0]) + " and " +
                  std::to_string(bed.bonds.pairs[b][1]) + " names a particle the bed does not hold");
    const auto i = a->second, j = c->second;
    if (p.state[i] == State::molten || p.state[j] == State::molten) continue;  // liquid carries no stress
    in[i] = in[j] = 1;
    const double Ts = bed.bonds.solidification_temperature[b];
    bond_T[i] = std::max(bond_T[i], Ts);
    bond_T[j] = std::max(bond_T[j], Ts);
    recorded.push_back({i, j});
  }
  if (recorded.empty()) throw Error("the bed holds no bonds between solid particles: nothing carries stress");
  // The substrate under the part and `margin` around it.
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  bool any_part = false;
  for (std::size_t i = 0; i < n; ++i)
    if (in[i] && p.state[i] != State::substrate) {
      lo = lo.cwiseMin(p.position[i]);
      hi = hi.cwiseMax(p.position[i]);
      any_part = true;
    }
  for (std::size_t i = 0; i < n; ++i) {
    if (p.state[i] != State::substrate || in[i]) continue;
    const Vec3& x = p.position[i];
    if (!any_part || (x.x() >= lo.x() - margin && x.x() <= hi.x() + margin && x.y() >= lo.y() - margin &&
                      x.y() <= hi.y() + margin))
      in[i] = 1;
  }
  Pick pk;
  std::vector<std::int64_t> body_of(n, -1);
  for (std::size_t i = 0; i < n; ++i)
    if (in[i]) {
      body_of[i] = static_cast<std::int64_t>(pk.index.size());
      pk.index.push_back(static_cast<std::uint32_t>(i));
      pk.bond_temperature.push_back(bond_T[i]);
    }
  std::unordered_set<std::uint64_t> seen;
  auto add = [&](std::uint32_t i, std::uint32_t j) {
    const auto a = static_cast<std::uint32_t>(body_of[i]), b = static_cast<std::uint32_t>(body_of[j]);
    if (seen.insert(pair_key(std::min(a, b), std::max(a, b))).second) pk.bonds.push_back({a, b});
  };
  for (const auto& b : recorded) add(b[0], b[1]);
  pk.recorded_bonds = pk.bonds.size();
  // The substrate is one piece, and joins the consolidated particles it touches (as the thermal network links
  // them: docs/stress.md).
  std::vector<Vec3> x;
  std::vector<double> r;
  for (auto i : pk.index) {
    x.push_back(p.position[i]);
    r.push_back(p.radius[i]);
  }
  std::vector<double> d(r);
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  const double d50 = 2.0 * d[d.size() / 2];
  for (const auto& pr : find_neighbour_pairs(x, r, periodic_box(bed.box), 1e-3 * d50)) {
    const auto i = pk.index[pr.i], j = pk.index[pr.j];
    const bool si = p.state[i] == State::substrate, sj = p.state[j] == State::substrate;
    if ((si && sj) || (si && p.state[j] == State::consolidated) || (sj && p.state[i] == State::consolidated)) add(i, j);
  }
  return pk;
}

// The smallest piece the body keeps: below it a bonded cluster is taken as loose powder stuck to the part.
constexpr std::size_t min_rigid_piece = 8;

// The rigid particles of a bond graph: those a central-force network holds (repeatedly dropping particles with
// fewer than three one- or two-bond neighbours: chain ends, dimers free to swing) in pieces of at least
// min_rigid_piece particles. Per particle its piece, numbered among the rigid ones, or -1; `count`: the pieces.
std::vector<std::int32_t> rigid_pieces(std::size_t n, const std::vector<std::array<std::uint32_t, 2>>& bonds,
                                       std::int32_t* count) {
  const auto alive = mechanics::held_particles(n, bonds);
  std::vector<std::size_t> piece_size;
  const auto piece = mechanics::pieces(n, bonds, alive, &piece_size);
  std::vector<std::int32_t> renumber(piece_size.size(), -1), out(n, -1);
  std::int32_t pieces = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!alive[i] || piece_size[static_cast<std::size_t>(piece[i])] < min_rigid_piece) continue;
    auto& r = renumber[static_cast<std::size_t>(piece[i])];
    if (r < 0) r = pieces++;
    out[i] = r;
  }
  if (count) *count = pieces;
  return out;
}

// Keeps the rigid part of the body (rigid_pieces). Each remaining piece is numbered (pk.piece); those holding none
// of the lowest particles float (on powder, in a print whose first layer did not fuse to the plate) and get
// supports of their own. Returns the particles dropped.
std::size_t keep_rigid(Pick& pk) {
  const std::size_t n = pk.index.size();
  std::int32_t pieces = 0;
  const auto rigid = rigid_pieces(n, pk.bonds, &pieces);
  std::vector<std::int64_t> new_of(n, -1);
  Pick out;
  for (std::size_t i = 0; i < n; ++i) {
    if (rigid[i] < 0) continue;
    new_of[i] = static_cast<std::int64_t>(out.index.size());
    out.index.push_back(pk.index[i]);
    out.bond_temperature.push_back(pk.bond_temperature[i]);
    out.piece.push_back(rigid[i]);
  }
  out.pieces = pieces;
  for (std::size_t b = 0; b < pk.bonds.size(); ++b) {
    const auto a = new_of[pk.bonds[b][0]], c = new_of[pk.bonds[b][1]];
    if (a < 0 || c < 0) continue;
    out.bonds.push_back({static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(c)});
    if (b < pk.recorded_bonds) ++out.recorded_bonds;
  }
  const std::size_t dropped = n - out.index.size();
  pk = std::move(out);
  if (pk.index.empty()) throw Error("no rigid piece in the bonded body: nothing carries stress");
  return dropped;
}

// Supports: the lowest particles clamped (Clamp::bottom), every piece that holds none of them (or every piece,
// Clamp::none) on 3-2-1 supports of its own. Returns the number of clamped particles; `floating` counts the
// pieces supported freely.
std::size_t place_supports(const std::vector<Vec3>& x, const std::vector<std::int32_t>& piece, std::int32_t pieces,
                           bool clamp_bottom, double band, mechanics::Load& load, std::size_t* floating) {
  const std::size_t n = x.size();
  load.fixed.assign(n, {0, 0, 0});
  std::vector<std::uint8_t> held(static_cast<std::size_t>(pieces), 0);
  std::size_t clamped = 0;
  if (clamp_bottom) {
    double zmin = 1e300;
    for (const auto& xi : x) zmin = std::min(zmin, xi.z());
    for (std::size_t i = 0; i < n; ++i)
      if (x[i].z() < zmin + band) {
        load.fixed[i] = {1, 1, 1};
        held[static_cast<std::size_t>(piece[i])] = 1;
        ++clamped;
      }
  }
  *floating = 0;
  for (std::int32_t q = 0; q < pieces; ++q) {
    if (held[static_cast<std::size_t>(q)]) continue;
    std::vector<Vec3> xs;
    std::vector<std::size_t> rows;
    for (std::size_t i = 0; i < n; ++i)
      if (piece[i] == q) {
        xs.push_back(x[i]);
        rows.push_back(i);
      }
    mechanics::Load sub;
    sub.fixed.assign(xs.size(), {0, 0, 0});
    if (xs.size() < 8)
      sub.fixed.assign(xs.size(), {1, 1, 1});  // too small to carry stress: held where it is
    else
      mechanics::support_free_body(xs, sub);
    for (std::size_t k = 0; k < rows.size(); ++k) load.fixed[rows[k]] = sub.fixed[k];
    ++*floating;
  }
  return clamped;
}

// Packing fraction for the cell volumes of powder-born particles: the bed's bulk between the substrate and the
// layer top (half a median diameter in from each), else of the body's own bounding box.
double cell_packing(const io::StageFile& bed, const Pick& pk, double d50) {
  const Particles& p = bed.particles;
  const double z0 = bed.layer.substrate_top + 0.5 * d50, z1 = bed.layer.top - 0.5 * d50;
  const bool lateral = (bed.box.hi - bed.box.lo).head<2>().minCoeff() > 0.0;
  if (lateral && z1 - z0 > d50) {
    Particles powder;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (p.state[i] != State::substrate) powder.add(p.position[i], p.radius[i], p.mass[i], 300.0, p.state[i], p.id[i]);
    const double phi = slab_packing(powder, bed.box, z0, z1);
    if (phi > 0.3 && phi < 0.8) return phi;
  }
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  double v = 0.0;
  for (auto i : pk.index)
    if (p.state[i] != State::substrate) {
      lo = lo.cwiseMin(p.position[i]);
      hi = hi.cwiseMax(p.position[i]);
    }
  lo.array() += d50;
  hi.array() -= d50;
  if ((hi - lo).minCoeff() <= 0.0) return 0.6;
  for (auto i : pk.index)
    if (p.state[i] != State::substrate && (p.position[i].array() >= lo.array()).all() &&
        (p.position[i].array() <= hi.array()).all())
      v += sphere_volume(p.radius[i]);
  const double phi = v / (hi - lo).prod();
  return phi > 0.3 && phi < 0.8 ? phi : 0.6;
}

std::uint64_t fnv(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

}  // namespace

BondedBlock bonded_block(const physics::SizeDistribution& psd, const Vec3& size, std::uint64_t seed) {
  DepositOptions o;
  o.psd = psd;
  const double dmax = psd.max_diameter(), d50 = psd.quantile(0.5, physics::SizeBasis::number);
  const double margin = 3.0 * dmax;
  o.extent_x = size.x() + 2 * margin;
  o.extent_y = size.y() + 2 * margin;
  o.periodic = false;
  o.layer_thickness = size.z() + 2 * margin;
  o.substrate_thickness = d50;
  o.seed = seed;
  o.overfill = 0.0;
  const auto dep = deposit(nullptr, o);
  const Particles& p = dep.bed.particles;
  BondedBlock b;
  const Vec3 lo(margin, margin, margin), hi = lo + size;
  double vs = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.state[i] == State::substrate) continue;
    const Vec3& x = p.position[i];
    if ((x.array() < lo.array()).any() || (x.array() > hi.array()).any()) continue;
    b.position.push_back(x - lo);
    b.radius.push_back(p.radius[i]);
    vs += sphere_volume(p.radius[i]);
  }
  b.hi = size;
  b.packing = vs / size.prod();
  for (double r : b.radius) b.volume.push_back(sphere_volume(r) / b.packing);
  PeriodicBox box;
  box.lo = Vec3::Constant(-1.0);
  box.hi = Vec3::Constant(1.0);
  for (const auto& pr : find_neighbour_pairs(b.position, b.radius, box, 1e-3 * d50)) b.bonds.push_back({pr.i, pr.j});
  // Rattlers and loose ends out: the largest held piece.
  const auto held = mechanics::held_particles(b.position.size(), b.bonds);
  std::vector<std::size_t> sizes;
  const auto piece = mechanics::pieces(b.position.size(), b.bonds, held, &sizes);
  if (sizes.empty()) throw Error("bonded block: no particle is held by its bonds");
  const auto big = static_cast<std::int32_t>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
  std::vector<std::int64_t> new_of(b.position.size(), -1);
  BondedBlock kept;
  kept.lo = b.lo;
  kept.hi = b.hi;
  kept.packing = b.packing;
  for (std::size_t i = 0; i < b.position.size(); ++i)
    if (piece[i] == big) {
      new_of[i] = static_cast<std::int64_t>(kept.position.size());
      kept.position.push_back(b.position[i]);
      kept.radius.push_back(b.radius[i]);
      kept.volume.push_back(b.volume[i]);
    }
  for (const auto& bd : b.bonds)
    if (new_of[bd[0]] >= 0 && new_of[bd[1]] >= 0)
      kept.bonds.push_back({static_cast<std::uint32_t>(new_of[bd[0]]), static_cast<std::uint32_t>(new_of[bd[1]])});
  return kept;
}

mechanics::Sample block_sample(const BondedBlock& b, const mechanics::ModelParameters& mp) {
  mechanics::Sample s;
  s.position = b.position;
  s.lo = b.lo;
  s.hi = b.hi;
  PeriodicBox box;
  box.lo = Vec3::Constant(-1.0);
  box.hi = Vec3::Constant(1.0);
  s.body = mechanics::build_body(b.position, b.volume, box, b.bonds, mp);
  return s;
}

std::string calibration_json(const mechanics::Calibration& c) {
  nlohmann::json j;
  j["version"] = calibration_version;
  j["youngs_modulus_Pa"] = c.parameters.youngs_modulus;
  j["spring_factor"] = c.parameters.spring_factor;
  j["volumetric_ratio"] = c.parameters.volumetric_ratio;
  j["yield_factor"] = c.parameters.yield_factor;
  j["fabric_factor"] = c.parameters.fabric_factor;
  j["measured_youngs_modulus_Pa"] = c.youngs_modulus;
  j["measured_youngs_modulus_xyz_Pa"] = c.youngs_modulus_axis;
  j["measured_poisson_ratio"] = c.poisson_ratio;
  j["poisson_floor"] = c.poisson_floor;
  j["poisson_reached"] = c.poisson_reached;
  j["plateau_stress_Pa"] = c.plateau_stress;
  j["plateau_slope"] = c.plateau_slope;
  j["sample_particles"] = c.particles;
  j["sample_springs"] = c.springs;
  j["tensile_tests"] = c.tests;
  return j.dump(1);
}

mechanics::Calibration calibration_from_json(const std::string& text, const std::string& where) {
  mechanics::Calibration c;
  try {
    const auto j = nlohmann::json::parse(text);
    if (j.at("version").get<int>() != calibration_version)
      throw Error(where + ": a calibration of another model version (" + std::to_string(j.at("version").get<int>()) +
                  ", this lpbf makes " + std::to_string(calibration_version) + ")");
    c.parameters.youngs_modulus = j.at("youngs_modulus_Pa").get<double>();
    c.parameters.spring_factor = j.at("spring_factor").get<double>();
    c.parameters.volumetric_ratio = j.at("volumetric_ratio").get<double>();
    c.parameters.yield_factor = j.at("yield_factor").get<double>();
    c.parameters.fabric_factor = j.at("fabric_factor").get<double>();
    c.youngs_modulus = j.value("measured_youngs_modulus_Pa", 0.0);
    c.youngs_modulus_axis = j.value("measured_youngs_modulus_xyz_Pa", std::array<double, 3>{});
    c.poisson_ratio = j.value("measured_poisson_ratio", 0.0);
    c.poisson_floor = j.value("poisson_floor", 0.0);
    c.poisson_reached = j.value("poisson_reached", true);
    c.plateau_stress = j.value("plateau_stress_Pa", 0.0);
    c.plateau_slope = j.value("plateau_slope", 0.0);
    c.particles = j.value("sample_particles", std::size_t{0});
    c.springs = j.value("sample_springs", std::size_t{0});
    c.tests = j.value("tensile_tests", 0);
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": not a stress calibration (" + std::string(e.what()) + ")");
  }
  if (!(c.parameters.youngs_modulus > 0.0) || !(c.parameters.spring_factor > 0.0) ||
      !(c.parameters.volumetric_ratio >= 0.0) || !(c.parameters.yield_factor > 0.0) ||
      !(c.parameters.fabric_factor > -1.0 && c.parameters.fabric_factor < 2.0))
    throw Error(where + ": calibration factors must be positive (the fabric factor in (−1, 2))");
  return c;
}

mechanics::Calibration calibrate_for_powder(const std::vector<double>& diameters, const physics::Material& m,
                                            std::uint64_t seed, const std::string& cache_dir, bool* from_cache) {
  if (diameters.empty()) throw Error("calibration: no powder particles to take the size distribution from");
  // The powder's sizes as 24 classes (number fractions).
  const auto [dmin_it, dmax_it] = std::minmax_element(diameters.begin(), diameters.end());
  const double dmin = *dmin_it, dmax = *dmax_it;
  std::vector<double> centres, counts;
  if (dmax - dmin < 1e-3 * dmax) {
    centres = {dmin};
    counts = {1.0};
  } else {
    const int bins = 24;
    counts.assign(bins, 0.0);
    for (int k = 0; k < bins; ++k) centres.push_back(dmin + (k + 0.5) * (dmax - dmin) / bins);
    for (double d : diameters) counts[std::min(bins - 1, static_cast<int>((d - dmin) / (dmax - dmin) * bins))] += 1.0;
    for (int k = bins - 1; k >= 0; --k)
      if (counts[static_cast<std::size_t>(k)] == 0.0) {
        centres.erase(centres.begin() + k);
        counts.erase(counts.begin() + k);
      }
  }
  const auto psd = physics::SizeDistribution::from_table(centres, counts,
                                                         physics::SizeDistribution::Table::number_fraction);
  const double d50 = psd.quantile(0.5, physics::SizeBasis::number);
  const Vec3 size = d50 * Vec3(14, 10, 10);
  std::ostringstream key;
  key.precision(10);
  key << "v" << calibration_version << " E" << m.youngs_modulus << " nu" << m.poisson_ratio << " sy"
      << m.yield_stress(293.0) << " seed" << seed;
  for (std::size_t k = 0; k < centres.size(); ++k) key << " " << centres[k] << ":" << counts[k];
  std::filesystem::path cache;
  if (!cache_dir.empty()) {
    char name[64];
    std::snprintf(name, sizeof name, "stress-calibration-%016llx.json", static_cast<unsigned long long>(fnv(key.str())));
    cache = std::filesystem::path(cache_dir) / name;
    std::ifstream in(cache);
    if (in) {
      std::stringstream text;
      text << in.rdbuf();
      try {
        auto c = calibration_from_json(text.str(), cache.string());
        if (from_cache) *from_cache = true;
        return c;
      } catch (const Error&) {
        // a stale or damaged cache entry: calibrate again and overwrite it
      }
    }
  }
  if (from_cache) *from_cache = false;
  const auto block = bonded_block(psd, size, seed);
  mechanics::ModelParameters mp;
  mp.youngs_modulus = m.youngs_modulus;
  auto sample = block_sample(block, mp);
  mechanics::CalibrationTargets t;
  t.youngs_modulus = m.youngs_modulus;
  t.poisson_ratio = m.poisson_ratio;
  t.yield_stress = m.yield_stress(293.0);
  auto c = mechanics::calibrate(sample, t, 1.5 * d50, [&m](double T) { return m.yield_stress(T); }, 293.0);
  if (!cache.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(cache.parent_path(), ec);
    if (!ec) {
      try {
        AtomicFile out(cache);
        std::ofstream(out.temp_path()) << calibration_json(c) << "\n";
        out.commit();
      } catch (const std::exception&) {
        // an unwritable cache only costs time
      }
    }
  }
  return c;
}

// The load increments' state between two of them, for a checkpoint (bytes::Writer) or from one (bytes::Reader):
// the body's state, where the increments stand, and the solve's figures so far. Everything else the stage
// rebuilds from its inputs as the first run did.
template <class Archive>
void transfer_increments(Archive& a, mechanics::State& st, mechanics::IncrementsDone& done, StressResult& res) {
  a.label("lpbf-stress increments 1");
  auto vectors = [&](std::vector<Vec3>& v) {
    a.list(v, [&](Vec3& x) {
      a(x.x());
      a(x.y());
      a(x.z());
    });
  };
  vectors(st.u);
  a.list(st.spring_offset);
  a.list(st.spring_plastic);
  a.list(st.volumetric_offset);
  a(done.next);
  vectors(done.last_step);
  a(res.increments);
  a(res.iterations);
  a(res.residual_evaluations);
  a(res.line_search_evaluations);
  a(res.preconditioner);
  a(res.residual);
  a(res.yielding_springs);
}

namespace {

// Step 1: the body's particles on the bed, their median diameter and cell volumes.
struct BodyParticles {
  Pick pk;
  std::vector<Vec3> x;          // position of each body particle
  std::vector<double> diam;     // diameters of the powder-born ones (all, where there are none): the calibration's
  double d50 = 0.0;
  std::vector<double> volume;   // m^3, cell volume
};

BodyParticles body_particles(const io::StageFile& bed, const physics::Material& m, double margin, StressResult& res) {
  const Particles& p = bed.particles;
  BodyParticles bp;
  bp.pk = pick_body(bed, margin);
  res.dropped_particles = keep_rigid(bp.pk);
  const auto& index = bp.pk.index;
  const std::size_t nb = index.size();
  bp.x.resize(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    bp.x[b] = p.position[index[b]];
    if (p.state[index[b]] != State::substrate) bp.diam.push_back(2.0 * p.radius[index[b]]);
  }
  if (bp.diam.empty())
    for (std::size_t b = 0; b < nb; ++b) bp.diam.push_back(2.0 * p.radius[index[b]]);
  std::vector<double> sorted(bp.diam);
  std::sort(sorted.begin(), sorted.end());
  bp.d50 = sorted[sorted.size() / 2];
  res.cell_packing = cell_packing(bed, bp.pk, bp.d50);
  const double rho = m.density_solid(293.0);
  bp.volume.resize(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    const auto i = index[b];
    bp.volume[b] = p.state[i] == State::substrate && p.mass[i] > 0.0 ? p.mass[i] / rho
                                                                     : sphere_volume(p.radius[i]) / res.cell_packing;
  }
  return bp;
}

// Step 2: the calibration (given, the previous layer's, or made on a block of this powder, cached), and the spring
// body with it; the plate's lattice is not the powder's packing the calibration saw, so its springs are scaled to
// give the lattice the material's E along z (the direction the part loads it).
// The model's micro-parameters: the calibration's, at the material's Young's modulus.
mechanics::ModelParameters model_parameters(const mechanics::Calibration& c, const physics::Material& m) {
  mechanics::ModelParameters mp = c.parameters;
  mp.youngs_modulus = m.youngs_modulus;
  return mp;
}

mechanics::Body spring_body(const io::StageFile& bed, const io::StageFile* previous, const StressOptions& o,
                            const BodyParticles& bp, StressResult& res) {
  const physics::Material& m = o.material;
  if (o.calibration) {
    res.calibration = *o.calibration;
  } else if (previous && !previous->mechanics.empty()) {
    res.calibration = calibration_from_json(previous->mechanics, "the previous stress file");
  } else {
    bool cached = false;
    res.calibration = calibrate_for_powder(bp.diam, m, o.calibration_seed, o.cache_dir, &cached);
    res.calibrated_here = !cached;
  }
  mechanics::Body body =
      mechanics::build_body(bp.x, bp.volume, periodic_box(bed.box), bp.pk.bonds, model_parameters(res.calibration, m));
  std::vector<std::uint8_t> lattice(bp.x.size(), 0);
  for (std::size_t b = 0; b < lattice.size(); ++b) lattice[b] = bed.particles.state[bp.pk.index[b]] == State::substrate;
  res.substrate_spring_factor = mechanics::scale_lattice_to_modulus(body, lattice, m.youngs_modulus);
  res.springs = body.springs.size();
  res.bonds = bp.pk.bonds.size();
  return body;
}

// The previous layer's stress file, by particle id: what each of its body particles carries on.
struct Carried {
  std::unordered_map<std::int64_t, std::uint32_t> of;  // previous-file index of each id still in its body
  const io::PointArray *reference = nullptr, *u = nullptr, *volumetric = nullptr;
  std::unordered_map<std::uint64_t, std::size_t> spring;  // previous spring index by its ids' pair key

  explicit Carried(const io::StageFile* previous) {
    if (!previous) return;
    auto get = [&](const char* name, std::size_t cols) -> const io::PointArray* {
      const auto it = previous->point_data.find(name);
      if (it == previous->point_data.end() || it->second.columns != cols)
        throw Error(std::string("the previous stress file has no '") + name + "' array");
      return &it->second;
    };
    reference = get("reference_temperature", 1);
    u = get("displacement", 3);
    volumetric = get("volumetric_strain", 1);
    const io::PointArray* in = get("in_body", 1);
    for (std::size_t i = 0; i < previous->particles.size(); ++i)
      if (in->values[i] > 0.5) of[previous->particles.id[i]] = static_cast<std::uint32_t>(i);
    for (std::size_t s = 0; s < previous->springs.pairs.size(); ++s)
      spring[pair_key(previous->springs.pairs[s][0], previous->springs.pairs[s][1])] = s;
  }
};

// The plate's stress-free temperature: given, the previous layer's, or its coldest particle (293 K without one).
double substrate_reference(const io::StageFile& bed, const io::StageFile* previous, const Carried& carried,
                           const BodyParticles& bp, const StressOptions& o) {
  if (o.substrate_reference) return *o.substrate_reference;
  if (carried.reference)
    for (const auto& [id, i] : carried.of)
      if (previous->particles.state[i] == State::substrate &&
          previous->particles.peak_temperature[i] < o.material.solidus)
        return carried.reference->values[i];
  double tmin = 1e300;
  for (auto i : bp.pk.index)
    if (bed.particles.state[i] == State::substrate) tmin = std::min(tmin, bed.particles.temperature[i]);
  return tmin < 1e300 ? tmin : 293.0;
}

// Step 3: the state at birth. Carried particles and springs keep the previous layer's state; what is new is born
// stress-free where it joined the part: at its bonds' solidification temperature (capped at the relaxation
// temperature), the plate's never-melted particles at its reference.
struct Birth {
  std::vector<double> T_ref, T_birth, T_now;  // K: stress-free, at birth (the previous layer's), now
  std::vector<double> eps_birth, eps_now;     // thermal strains at birth and now
};

Birth state_at_birth(const io::StageFile& bed, const io::StageFile* previous, const StressOptions& o,
                     const BodyParticles& bp, const mechanics::Body& body, mechanics::State& st, StressResult& res) {
  const Particles& p = bed.particles;
  const physics::Material& m = o.material;
  const std::size_t nb = bp.pk.index.size();
  const Carried carried(previous);
  const double plate_ref = substrate_reference(bed, previous, carried, bp, o);
  Birth b;
  b.T_ref.resize(nb), b.T_birth.resize(nb), b.T_now.resize(nb);
  std::vector<double> v_prev(nb, 0.0);
  st.reset(body);
  for (std::size_t k = 0; k < nb; ++k) {
    const auto i = bp.pk.index[k];
    b.T_now[k] = o.temperature ? *o.temperature : p.temperature[i];
    const auto it = carried.of.find(p.id[i]);
    if (it != carried.of.end()) {
      const auto q = it->second;
      b.T_ref[k] = carried.reference->values[q];
      b.T_birth[k] = previous->particles.temperature[q];
      st.u[k] = Vec3(carried.u->values[3 * q], carried.u->values[3 * q + 1], carried.u->values[3 * q + 2]);
      v_prev[k] = carried.volumetric->values[q];
    } else {
      ++res.born_particles;
      const bool never_melted = p.peak_temperature[i] < m.solidus;
      if (p.state[i] == State::substrate && never_melted)
        b.T_ref[k] = plate_ref;
      else if (bp.pk.bond_temperature[k] > 0.0)
        b.T_ref[k] = std::min(bp.pk.bond_temperature[k], m.relaxation_temperature);
      else
        b.T_ref[k] = never_melted ? plate_ref : m.relaxation_temperature;
      b.T_birth[k] = b.T_ref[k];
    }
  }
  const double alpha = m.thermal_expansion;
  b.eps_birth.resize(nb), b.eps_now.resize(nb);
  for (std::size_t k = 0; k < nb; ++k) {
    b.eps_birth[k] = alpha * (b.T_birth[k] - b.T_ref[k]);
    b.eps_now[k] = alpha * (b.T_now[k] - b.T_ref[k]);
  }
  // Springs: carried, or born with no elastic elongation in the state at birth.
  for (std::size_t s = 0; s < body.springs.size(); ++s) {
    const auto& sp = body.springs[s];
    const auto it = carried.spring.find(pair_key(p.id[bp.pk.index[sp.i]], p.id[bp.pk.index[sp.j]]));
    if (it != carried.spring.end()) {
      st.spring_offset[s] = previous->springs.offset[it->second];
      st.spring_plastic[s] = previous->springs.plastic[it->second];
    } else {
      ++res.born_springs;
      st.spring_offset[s] = mechanics::spring_elongation(body, st, b.eps_birth, s);
    }
  }
  // Volumetric term: the elastic volumetric strain at birth is the previous layer's (0 for new particles).
  for (std::size_t k = 0; k < nb; ++k)
    st.volumetric_offset[k] = mechanics::volumetric_strain(body, st, b.eps_birth, k) - v_prev[k];
  return b;
}

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// One equilibrium's figures into the result; throws when it did not converge.
void record_solve(const mechanics::SolveReport& rep, StressResult& res) {
  res.iterations += rep.iterations;
  res.residual_evaluations += rep.residual_evaluations;
  res.line_search_evaluations += rep.line_search_evaluations;
  res.preconditioner = rep.preconditioner;
  res.residual = rep.residual;
  res.yielding_springs = rep.yielding;
  if (!rep.converged)
    throw Error("the stress equilibrium did not converge (relative residual " + std::to_string(rep.residual) + ")");
}

// Step 4: the thermal load from the state at birth to now, in increments of at most max_increment (plasticity),
// each an equilibrium on the supports (clamped bottom or free); resumable between two increments.
void load_thermal_strain(const StressOptions& o, const BodyParticles& bp, const mechanics::Body& body, const Birth& b,
                         const mechanics::SolveOptions& so, mechanics::State& st, StressResult& res) {
  const std::size_t nb = bp.x.size();
  mechanics::Load load;
  res.clamped_particles = place_supports(bp.x, bp.pk.piece, bp.pk.pieces, o.clamp == Clamp::bottom, 0.5 * bp.d50,
                                         load, &res.floating_pieces);
  load.prescribed = st.u;
  double dT = 0.0;
  for (std::size_t k = 0; k < nb; ++k) dT = std::max(dT, std::abs(b.T_now[k] - b.T_birth[k]));
  res.increments = so.yield_stress ? std::max(1, static_cast<int>(std::ceil(dT / o.max_increment))) : 1;
  load.thermal_strain.resize(nb);
  load.temperature.resize(nb);
  // Resumed: the state an interrupted run left between two increments (the same inputs rebuilt everything else).
  mechanics::IncrementsDone done;
  if (!o.checkpoint.resume.empty()) {
    const int increments = res.increments;
    const std::size_t springs = st.spring_offset.size();
    bytes::Reader r(o.checkpoint.resume, "stress checkpoint");
    transfer_increments(r, st, done, res);
    r.expect_end();
    if (res.increments != increments || st.u.size() != nb || st.spring_offset.size() != springs ||
        st.spring_plastic.size() != springs || st.volumetric_offset.size() != nb || done.next < 1 ||
        done.next > increments + 1)
      throw Error("stress checkpoint: its state belongs to another body or load (" + std::to_string(st.u.size()) +
                  " particles, " + std::to_string(res.increments) + " increments; this run: " + std::to_string(nb) +
                  ", " + std::to_string(increments) + ")");
  }
  auto save = [&](const mechanics::IncrementsDone& at) {
    if (!o.checkpoint.save) return;
    mechanics::IncrementsDone copy = at;
    bytes::Writer w;
    transfer_increments(w, st, copy, res);
    o.checkpoint.save(w.take(), "load increment " + std::to_string(at.next) + " of " + std::to_string(res.increments));
  };
  auto t_phase = Clock::now();
  const mechanics::Equilibrium equilibrium(body, load.fixed, o.factor_cache);
  res.factorisation_time += seconds_since(t_phase);
  t_phase = Clock::now();
  mechanics::solve_increments(
      equilibrium, st, load, so, res.increments,
      [&](int k, mechanics::Load& l) {
        const double lam = static_cast<double>(k) / res.increments;
        for (std::size_t i = 0; i < nb; ++i) {
          l.thermal_strain[i] = b.eps_birth[i] + lam * (b.eps_now[i] - b.eps_birth[i]);
          l.temperature[i] = b.T_birth[i] + lam * (b.T_now[i] - b.T_birth[i]);
        }
      },
      [&](int k, const mechanics::SolveReport& rep) {
        record_solve(rep, res);
        if (o.progress) o.progress(0.05 + 0.85 * k / res.increments);
      },
      &done, save);
  res.solve_time += seconds_since(t_phase);
}

// The bonds whose two ends both have a new index (`renumber`: -1 for the particles left out), in those indices.
std::vector<std::array<std::uint32_t, 2>> bonds_among(const std::vector<std::array<std::uint32_t, 2>>& bonds,
                                                      const std::vector<std::int64_t>& renumber) {
  std::vector<std::array<std::uint32_t, 2>> out;
  for (const auto& bd : bonds)
    if (renumber[bd[0]] >= 0 && renumber[bd[1]] >= 0)
      out.push_back({static_cast<std::uint32_t>(renumber[bd[0]]), static_cast<std::uint32_t>(renumber[bd[1]])});
  return out;
}

// Step 5 (--release): the part without the substrate, free, from the clamped state.
struct Released {
  std::vector<std::uint32_t> keep;  // body index of each part particle
  mechanics::Body body;
  mechanics::State state;
  std::vector<double> eps;          // thermal strain now
};

Released release_part(const io::StageFile& bed, const BodyParticles& bp, const physics::Material& m,
                      const mechanics::Body& body, const mechanics::State& st, const Birth& b,
                      const mechanics::SolveOptions& so, mechanics::FactorCache* cache, StressResult& res) {
  const Particles& p = bed.particles;
  const auto& pk = bp.pk;
  const std::size_t nb = pk.index.size();
  Released rel;
  std::vector<std::int64_t> part_of(nb, -1);
  std::vector<std::uint32_t>& keep = rel.keep;
  for (std::size_t k = 0; k < nb; ++k)
    if (p.state[pk.index[k]] != State::substrate) {
      part_of[k] = static_cast<std::int64_t>(keep.size());
      keep.push_back(static_cast<std::uint32_t>(k));
    }
  if (keep.size() < 3) throw Error("--release: the bed holds no part above the substrate");
  {
    // What only the plate held (chain ends, pieces too small once it is cut away) is loose: dropped as
    // keep_rigid drops it from the body, so it cannot swing freely in the released part.
    const auto held = rigid_pieces(keep.size(), bonds_among(pk.bonds, part_of), nullptr);
    std::vector<std::uint32_t> rigid;
    std::fill(part_of.begin(), part_of.end(), -1);
    for (std::size_t k = 0; k < keep.size(); ++k)
      if (held[k] >= 0) {
        part_of[keep[k]] = static_cast<std::int64_t>(rigid.size());
        rigid.push_back(keep[k]);
      }
    res.dropped_at_release = keep.size() - rigid.size();
    keep = std::move(rigid);
    if (keep.size() < 3) throw Error("--release: no rigid piece of the part is left without the plate");
  }
  std::vector<Vec3> xp;
  std::vector<double> vp;
  rel.eps.resize(keep.size());
  for (std::size_t k = 0; k < keep.size(); ++k) {
    xp.push_back(bp.x[keep[k]]);
    vp.push_back(bp.volume[keep[k]]);
    rel.eps[k] = b.eps_now[keep[k]];
  }
  const auto bonds = bonds_among(pk.bonds, part_of);
  rel.body = mechanics::build_body(xp, vp, periodic_box(bed.box), bonds, model_parameters(res.calibration, m));
  rel.state.reset(rel.body);
  for (std::size_t k = 0; k < keep.size(); ++k) rel.state.u[k] = st.u[keep[k]];
  std::unordered_map<std::uint64_t, std::size_t> clamped_spring;
  for (std::size_t s = 0; s < body.springs.size(); ++s) clamped_spring[pair_key(body.springs[s].i, body.springs[s].j)] = s;
  for (std::size_t s = 0; s < rel.body.springs.size(); ++s) {
    const auto& sp = rel.body.springs[s];
    const auto it = clamped_spring.find(pair_key(keep[sp.i], keep[sp.j]));
    if (it != clamped_spring.end()) {
      rel.state.spring_offset[s] = st.spring_offset[it->second];
      rel.state.spring_plastic[s] = st.spring_plastic[it->second];
    } else {  // a spring that joined two part particles through the substrate: gone with it
      rel.state.spring_offset[s] = mechanics::spring_elongation(rel.body, rel.state, rel.eps, s);
    }
  }
  for (std::size_t k = 0; k < keep.size(); ++k) {
    const double v_clamped = mechanics::volumetric_strain(body, st, b.eps_now, keep[k]);
    rel.state.volumetric_offset[k] = mechanics::volumetric_strain(rel.body, rel.state, rel.eps, k) - v_clamped;
  }
  mechanics::Load pl;
  {
    std::vector<std::size_t> sizes;
    const auto piece = mechanics::pieces(keep.size(), bonds, std::vector<std::uint8_t>(keep.size(), 1), &sizes);
    std::size_t floating = 0;
    place_supports(xp, piece, static_cast<std::int32_t>(sizes.size()), false, 0.0, pl, &floating);
  }
  pl.prescribed = rel.state.u;
  pl.thermal_strain = rel.eps;
  pl.temperature.resize(keep.size());
  for (std::size_t k = 0; k < keep.size(); ++k) pl.temperature[k] = b.T_now[keep[k]];
  const auto before = rel.state.u;
  auto t_phase = Clock::now();
  const mechanics::Equilibrium released(rel.body, pl.fixed, cache);
  res.factorisation_time += seconds_since(t_phase);
  t_phase = Clock::now();
  record_solve(released.solve(rel.state, pl, so), res);
  res.solve_time += seconds_since(t_phase);
  std::vector<Vec3> du(keep.size());
  for (std::size_t k = 0; k < keep.size(); ++k) du[k] = rel.state.u[k] - before[k];
  const auto dist = mechanics::distortion(xp, du);
  res.distortion_after_release = dist.max;
  res.rms_distortion_after_release = dist.rms;
  return rel;
}

// Step 6: the stress file (per particle stress, von Mises, displacement, plastic strain, and the state the next
// layer carries on) and the part's figures: maxima, volume-weighted means, shape change, stress against height.
// `out_body`: the body index of each output particle's row, `final_*` the body solved last (the part when released).
void write_outputs(const io::StageFile& bed, const StressOptions& o, const BodyParticles& bp, const Birth& b,
                   const std::vector<std::uint32_t>& out_body, const mechanics::Body& final_body,
                   const mechanics::State& final_state, const std::vector<double>& final_eps, StressResult& res) {
  const Particles& p = bed.particles;
  const auto& pk = bp.pk;
  const auto ps = mechanics::particle_stress(final_body, final_state, final_eps);
  res.bed = bed;
  io::StageFile& out = res.bed;
  out.stage = "stress";
  out.point_data.clear();
  std::vector<std::int64_t> row_of(p.size(), -1);  // output body index of each bed particle
  for (std::size_t k = 0; k < out_body.size(); ++k) row_of[pk.index[out_body[k]]] = static_cast<std::int64_t>(k);
  if (o.release) {  // the part alone, off the plate
    std::vector<std::size_t> keep;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (row_of[i] >= 0) keep.push_back(i);
    std::vector<std::int64_t> kept_rows;
    for (auto i : keep) kept_rows.push_back(row_of[i]);
    out.particles.keep(keep);
    row_of = kept_rows;
    std::unordered_set<std::int64_t> ids(out.particles.id.begin(), out.particles.id.end());
    io::Bonds kept;
    for (std::size_t k = 0; k < bed.bonds.pairs.size(); ++k)
      if (ids.count(bed.bonds.pairs[k][0]) && ids.count(bed.bonds.pairs[k][1])) {
        kept.pairs.push_back(bed.bonds.pairs[k]);
        kept.solidification_temperature.push_back(bed.bonds.solidification_temperature[k]);
      }
    out.bonds = kept;
  }
  const std::size_t n_out = out.particles.size();
  auto array = [&](const char* name, std::size_t cols, const char* unit) -> io::PointArray& {
    auto& a = out.point_data[name];
    a.columns = cols;
    a.unit = unit;
    a.values.assign(n_out * cols, 0.0);
    return a;
  };
  auto& a_stress = array("stress", 6, "Pa");
  auto& a_vm = array("von_mises", 1, "Pa");
  auto& a_u = array("displacement", 3, "m");
  auto& a_ep = array("plastic_strain", 1, "");
  auto& a_ref = array("reference_temperature", 1, "K");
  auto& a_v = array("volumetric_strain", 1, "");
  auto& a_in = array("in_body", 1, "");
  if (o.temperature)
    for (auto& T : out.particles.temperature) T = *o.temperature;
  double vm_sum = 0.0, vol_sum = 0.0;
  std::size_t n_part = 0;
  double zlo = 1e300, zhi = -1e300;
  for (std::size_t i = 0; i < n_out; ++i) {
    const auto k = row_of[i];
    if (k < 0) continue;
    const auto kk = static_cast<std::size_t>(k);
    for (int c = 0; c < 6; ++c) a_stress.values[6 * i + c] = ps.stress[kk][static_cast<std::size_t>(c)];
    a_vm.values[i] = ps.von_mises[kk];
    for (int c = 0; c < 3; ++c) a_u.values[3 * i + c] = final_state.u[kk][c];
    a_ep.values[i] = ps.plastic_strain[kk];
    a_ref.values[i] = b.T_ref[out_body[kk]];
    a_v.values[i] = mechanics::volumetric_strain(final_body, final_state, final_eps, kk);
    a_in.values[i] = 1.0;
    res.max_displacement = std::max(res.max_displacement, final_state.u[kk].norm());
    if (out.particles.state[i] == State::substrate) {
      ++res.substrate_particles;
      continue;
    }
    ++n_part;
    const double w = final_body.volume[kk];
    res.max_von_mises = std::max(res.max_von_mises, ps.von_mises[kk]);
    res.max_plastic_strain = std::max(res.max_plastic_strain, ps.plastic_strain[kk]);
    vm_sum += w * ps.von_mises[kk];
    for (int c = 0; c < 6; ++c) res.mean_stress[static_cast<std::size_t>(c)] += w * ps.stress[kk][static_cast<std::size_t>(c)];
    vol_sum += w;
    zlo = std::min(zlo, out.particles.position[i].z());
    zhi = std::max(zhi, out.particles.position[i].z());
  }
  res.body_particles = out_body.size();
  res.part_particles = n_part;
  {
    // The part's shape change: its particles' displacements with their rigid motion removed; and the 99th
    // percentile of von Mises (the maximum is one particle's virial).
    std::vector<Vec3> xs, us;
    std::vector<double> vms;
    for (std::size_t i = 0; i < n_out; ++i)
      if (row_of[i] >= 0 && out.particles.state[i] != State::substrate) {
        const auto kk = static_cast<std::size_t>(row_of[i]);
        xs.push_back(out.particles.position[i]);
        us.push_back(final_state.u[kk]);
        vms.push_back(ps.von_mises[kk]);
      }
    if (!xs.empty()) {
      const auto d = mechanics::distortion(xs, us);
      res.shape_distortion = d.max;
      res.rms_shape_distortion = d.rms;
      const auto k = static_cast<std::ptrdiff_t>(0.99 * static_cast<double>(vms.size() - 1));
      std::nth_element(vms.begin(), vms.begin() + k, vms.end());
      res.p99_von_mises = vms[static_cast<std::size_t>(k)];
    }
  }
  if (vol_sum > 0.0) {
    res.mean_von_mises = vm_sum / vol_sum;
    for (auto& c : res.mean_stress) c /= vol_sum;
    // Stress against height: bins of one median diameter.
    const double d50 = bp.d50;
    const int bins = std::max(1, static_cast<int>(std::ceil((zhi - zlo) / d50)));
    res.profile.assign(static_cast<std::size_t>(bins), {});
    for (int k = 0; k < bins; ++k) res.profile[static_cast<std::size_t>(k)].z = zlo + (k + 0.5) * d50;
    for (std::size_t i = 0; i < n_out; ++i) {
      if (row_of[i] < 0 || out.particles.state[i] == State::substrate) continue;
      const int k = std::min(bins - 1, static_cast<int>((out.particles.position[i].z() - zlo) / d50));
      auto& row = res.profile[static_cast<std::size_t>(k)];
      ++row.particles;
      for (int c = 0; c < 6; ++c) row.stress[static_cast<std::size_t>(c)] += a_stress.values[6 * i + c];
      row.von_mises += a_vm.values[i];
    }
    for (auto& row : res.profile)
      if (row.particles) {
        for (auto& c : row.stress) c /= static_cast<double>(row.particles);
        row.von_mises /= static_cast<double>(row.particles);
      }
  }
  // The state for the next layer.
  out.springs = {};
  for (std::size_t s = 0; s < final_body.springs.size(); ++s) {
    const auto& sp = final_body.springs[s];
    out.springs.pairs.push_back({p.id[pk.index[out_body[sp.i]]], p.id[pk.index[out_body[sp.j]]]});
    out.springs.offset.push_back(final_state.spring_offset[s]);
    out.springs.plastic.push_back(final_state.spring_plastic[s]);
  }
  out.mechanics = calibration_json(res.calibration);
}

}  // namespace

StressResult stress(const io::StageFile& bed, const io::StageFile* previous, const StressOptions& o) {
  const auto t_start = Clock::now();
  const physics::Material& m = o.material;
  if (!(m.youngs_modulus > 0.0) || !(m.thermal_expansion > 0.0))
    throw Error("material " + m.name + ": the stress stage needs its Young's modulus and thermal expansion");
  if (previous && previous->stage != "stress")
    throw UsageError("the previous state must be a stress file, got a '" + previous->stage + "' file");
  StressResult res;
  const BodyParticles bp = body_particles(bed, m, o.substrate_margin, res);
  const mechanics::Body body = spring_body(bed, previous, o, bp, res);
  if (o.progress) o.progress(0.05);
  mechanics::State st;
  const Birth birth = state_at_birth(bed, previous, o, bp, body, st, res);
  mechanics::SolveOptions so;
  so.tolerance = o.tolerance;
  if (o.plasticity && !m.yield_table.empty()) so.yield_stress = [&m](double T) { return m.yield_stress(T); };
  load_thermal_strain(o, bp, body, birth, so, st, res);
  if (o.release) {
    const Released rel = release_part(bed, bp, m, body, st, birth, so, o.factor_cache, res);
    if (o.progress) o.progress(0.95);
    write_outputs(bed, o, bp, birth, rel.keep, rel.body, rel.state, rel.eps, res);
  } else {
    if (o.progress) o.progress(0.95);
    std::vector<std::uint32_t> all(bp.x.size());
    std::iota(all.begin(), all.end(), 0u);
    write_outputs(bed, o, bp, birth, all, body, st, birth.eps_now, res);
  }
  res.wall_time = seconds_since(t_start);
  if (o.progress) o.progress(1.0);
  return res;
}

}  // namespace lpbf::stages
