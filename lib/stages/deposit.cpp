// Stage "deposit": scene (substrate or previous bed), particle count and sizes, the method, the bed's figures.
// See deposit.hpp for the model choices and their sources.
#include "stages/deposit.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <limits>
#include <cmath>
#include <numbers>
#include <random>

#include "core/error.hpp"
#include "particles/neighbours.hpp"

namespace lpbf::stages {

using physics::SizeBasis;

bool slips_through(double d, double spacing) { return d < (std::numbers::sqrt2 - 1.0) * spacing; }

double substrate_spacing(const physics::SizeDistribution& psd) {
  double s = psd.quantile(0.5, SizeBasis::mass);
  // A sphere smaller than (√2 − 1) × spacing passes between four touching lattice spheres: shrink the lattice.
  const double limit = psd.min_diameter() / (std::numbers::sqrt2 - 1.0) * 0.999;
  return std::min(s, limit);
}

Particles make_substrate(const io::Box& box, double thickness, double spacing, double density, double temperature) {
  Particles p;
  if (thickness <= 0.0) return p;
  const Vec3 len = box.hi - box.lo;
  const int nx = std::max(1, int(std::lround(len.x() / spacing)));
  const int ny = std::max(1, int(std::lround(len.y() / spacing)));
  const int nz = std::max(1, int(std::lround(thickness / spacing)));
  const double ax = len.x() / nx, ay = len.y() / ny, az = spacing;
  // Touching along the widest pitch (the others overlap by their difference, a fraction of a percent): every
  // lattice neighbour is then in contact, whatever the box's rounding (a gap along one axis would cut its links).
  const double r = 0.5 * std::max({ax, ay, az});
  const double cell_mass = density * ax * ay * az;
  p.reserve(std::size_t(nx) * ny * nz);
  std::int64_t id = 0;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        p.add(Vec3(box.lo.x() + (i + 0.5) * ax, box.lo.y() + (j + 0.5) * ay, -r - k * az), r, cell_mass, temperature,
              State::substrate, id++, 0, 0);
  return p;
}

double slab_packing(const Particles& p, const io::Box& box, double z0, double z1) {
  if (!(z1 > z0)) return 0.0;
  double v = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double zc = p.position[i].z(), r = p.radius[i];
    const double a = std::max(z0, zc - r) - zc, b = std::min(z1, zc + r) - zc;
    if (b <= a) continue;
    v += std::numbers::pi * (r * r * (b - a) - (b * b * b - a * a * a) / 3.0);
  }
  const Vec3 len = box.hi - box.lo;
  return v / (len.x() * len.y() * (z1 - z0));
}

ContactFigures contact_figures(const Particles& p, const io::Box& box, const std::vector<char>& selected,
                               double tolerance) {
  ContactFigures out;
  std::size_t count = 0, contacts = 0;
  double r_max = 0.0, z_lo = std::numeric_limits<double>::infinity(), z_hi = -z_lo;
  for (std::size_t i = 0; i < p.size(); ++i) {
    r_max = std::max(r_max, p.radius[i]);
    if (!selected[i]) continue;
    ++count;
    z_lo = std::min(z_lo, p.position[i].z() - p.radius[i]);
    z_hi = std::max(z_hi, p.position[i].z() + p.radius[i]);
  }
  if (count == 0) return out;
  const double max_gap = tolerance * 2.0 * r_max;
  // Only pairs with a selected particle count: search among the particles whose z extent reaches the selected
  // ones' [z_lo, z_hi] (within max_gap). The rest of a deep floor (a fine substrate lattice has tens of
  // particles per cell of the largest diameter) would cost far more than the layer itself and add nothing.
  std::vector<Vec3> position;
  std::vector<double> radius;
  std::vector<char> sel;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double z = p.position[i].z(), r = p.radius[i];
    if (!selected[i] && (z + r < z_lo - max_gap || z - r > z_hi + max_gap)) continue;
    position.push_back(p.position[i]);
    radius.push_back(r);
    sel.push_back(selected[i]);
  }
  PeriodicBox pb;
  pb.lo = box.lo;
  pb.hi = box.hi;
  pb.periodic = {box.periodic[0], box.periodic[1], false};
  const auto pairs = find_neighbour_pairs(position, radius, pb, max_gap);
  for (const auto& q : pairs) {
    if (!sel[q.i] && !sel[q.j]) continue;
    const double ri = radius[q.i], rj = radius[q.j];
    if (q.gap <= tolerance * (ri + rj)) contacts += std::size_t(sel[q.i] != 0) + std::size_t(sel[q.j] != 0);
    if (q.gap < 0.0) out.max_overlap = std::max(out.max_overlap, -q.gap / (2.0 * std::min(ri, rj)));
  }
  out.coordination = double(contacts) / double(count);
  return out;
}

namespace {

// Mean over lateral columns (side = `cell`) of the highest z + r of the selected particles.
double surface_height(const Particles& p, const io::Box& box, const std::vector<char>& selected, double cell) {
  const Vec3 len = box.hi - box.lo;
  const int nx = std::max(1, int(len.x() / cell)), ny = std::max(1, int(len.y() / cell));
  std::vector<double> top(std::size_t(nx) * ny, -std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!selected[i]) continue;
    const int ix = std::clamp(int((p.position[i].x() - box.lo.x()) / len.x() * nx), 0, nx - 1);
    const int iy = std::clamp(int((p.position[i].y() - box.lo.y()) / len.y() * ny), 0, ny - 1);
    double& t = top[std::size_t(iy) * nx + ix];
    t = std::max(t, p.position[i].z() + p.radius[i]);
  }
  double sum = 0.0;
  std::size_t n = 0;
  for (double t : top)
    if (std::isfinite(t)) sum += t, ++n;
  return n ? sum / double(n) : 0.0;
}

double median_diameter_by_mass(const Particles& p, const std::vector<char>& selected) {
  std::vector<double> d;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (selected[i]) d.push_back(2.0 * p.radius[i]);
  return d.empty() ? 0.0 : physics::sample_quantile(d, 0.5, SizeBasis::mass);
}

}  // namespace

BedMetrics bed_metrics(const Particles& p, const io::Box& box, const io::LayerInfo& layer, double layer_bottom,
                       std::array<double, 2> bulk_band, double contact_tolerance, double bulk_margin) {
  BedMetrics m;
  m.count = p.size();
  std::vector<char> in_layer(p.size(), 0);
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.layer[i] == layer.index && p.state[i] == State::powder) {
      in_layer[i] = 1;
      ++m.layer_count;
    }
  m.layer_packing = slab_packing(p, box, layer_bottom, layer.top);
  const double d50 = median_diameter_by_mass(p, in_layer);
  // Packing profile in bins of D50/4, and the surface: the top of the highest bin still at least half dense (0.3),
  // so a few perched particles do not lift it.
  double z_top = layer.top;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (in_layer[i]) z_top = std::max(z_top, p.position[i].z() + p.radius[i]);
  m.surface = layer.top;
  if (d50 > 0.0) {
    const double bin = 0.25 * d50;
    std::vector<double> edge;  // bin z0 values; bin k is [edge[k], edge[k] + bin]
    for (double z = layer_bottom - 2.0 * d50; z < z_top + bin; z += bin) edge.push_back(z);
    // One pass over the particles (each meets a few bins), not one per bin: a deep floor is most of the bed.
    std::vector<double> volume(edge.size(), 0.0);
    for (std::size_t i = 0; i < p.size() && !edge.empty(); ++i) {
      const double zc = p.position[i].z(), r = p.radius[i];
      if (zc + r <= edge.front() || zc - r >= edge.back() + bin) continue;
      auto k = std::size_t(std::upper_bound(edge.begin(), edge.end(), zc - r) - edge.begin());
      if (k > 0) --k;
      for (; k < edge.size() && edge[k] < zc + r; ++k) {
        const double a = std::max(edge[k], zc - r) - zc, b = std::min(edge[k] + bin, zc + r) - zc;
        if (b > a) volume[k] += std::numbers::pi * (r * r * (b - a) - (b * b * b - a * a * a) / 3.0);
      }
    }
    const Vec3 len = box.hi - box.lo;
    for (std::size_t k = 0; k < edge.size(); ++k)
      m.profile.push_back({edge[k] + 0.5 * bin, volume[k] / (len.x() * len.y() * bin)});
    for (auto it = m.profile.rbegin(); it != m.profile.rend(); ++it)
      if ((*it)[1] >= 0.3) {
        m.surface = (*it)[0] + 0.5 * bin;
        break;
      }
  }
  if (bulk_band[1] > bulk_band[0]) {
    m.bulk_band = bulk_band;
  } else {
    m.bulk_band = {layer_bottom + bulk_margin * d50, m.surface - bulk_margin * d50};
    if (!(m.bulk_band[1] > m.bulk_band[0])) m.bulk_band = {layer_bottom, layer.top};
  }
  m.bulk_packing = slab_packing(p, box, m.bulk_band[0], m.bulk_band[1]);
  const auto contacts = contact_figures(p, box, in_layer, contact_tolerance);
  m.coordination = contacts.coordination;
  m.max_overlap = contacts.max_overlap;
  return m;
}

namespace {

std::string metres(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", x);
  return std::string(buf) + " m";
}

// The lattice spacing of a fresh substrate: the explicit one (checked) or the powder's default.
double lattice_spacing(const DepositOptions& o) {
  const double s = o.substrate_spacing;
  if (s == 0.0) {
    if (o.psd.grid().empty())
      throw UsageError("--substrate-spacing: no powder size distribution to take the default spacing from");
    return substrate_spacing(o.psd);
  }
  if (!(s > 0.0) || !std::isfinite(s)) throw UsageError("--substrate-spacing must be positive (0: from the powder)");
  if (s > o.substrate_thickness * (1.0 + 1e-9))
    throw UsageError("--substrate-spacing " + metres(s) + " is larger than --substrate-thickness " +
                     metres(o.substrate_thickness) + ": the substrate must hold at least one row");
  if (s > std::min(o.extent_x, o.extent_y) * (1.0 + 1e-9))
    throw UsageError("--substrate-spacing " + metres(s) + " is larger than the extent (" + metres(o.extent_x) +
                     " x " + metres(o.extent_y) + ")");
  if (o.powder && slips_through(o.psd.min_diameter(), s))
    throw UsageError("--substrate-spacing " + metres(s) + " is too coarse for the powder: its smallest particle (" +
                     metres(o.psd.min_diameter()) + ") slips through the lattice holes; at most " +
                     metres(o.psd.min_diameter() / (std::numbers::sqrt2 - 1.0)));
  return s;
}

}  // namespace

DepositResult deposit(const io::StageFile* previous, const DepositOptions& o) {
  if (!(o.layer_thickness > 0.0)) throw UsageError("layer thickness must be positive");
  if (!(o.density > 0.0)) throw UsageError("density must be positive");
  if (!(o.temperature > 0.0)) throw UsageError("temperature must be positive (K)");
  if (!o.powder && previous)
    throw UsageError("--powder none makes a fresh substrate (layer 1) and takes no previous bed");
  if (o.powder && o.psd.grid().empty()) throw UsageError("deposit: no powder size distribution");
  DepositResult res;
  io::StageFile& bed = res.bed;
  bed.stage = "deposit";
  Particles floor;
  double floor_z = 0.0, layer_bottom = 0.0, surface = 0.0;
  if (previous) {
    bed.box = previous->box;
    bed.material = previous->material;
    bed.layer = previous->layer;
    bed.bonds = previous->bonds;
    floor = previous->particles;
    layer_bottom = previous->layer.index > 0 ? previous->layer.top : previous->layer.substrate_top;
    bed.layer.index = previous->layer.index + 1;
    bed.layer.thickness = o.layer_thickness;
    bed.layer.top = layer_bottom + o.layer_thickness;
    floor_z = bed.box.lo.z();
    for (std::size_t i = 0; i < floor.size(); ++i) floor_z = std::min(floor_z, floor.position[i].z() - floor.radius[i]);
    std::vector<char> all(floor.size(), 1);
    double d_max = 0.0;
    for (double r : floor.radius) d_max = std::max(d_max, 2.0 * r);
    surface = floor.empty() ? floor_z : surface_height(floor, bed.box, all, std::max(d_max, o.psd.max_diameter()));
  } else {
    if (!(o.extent_x > 0.0 && o.extent_y > 0.0)) throw UsageError("extent must be positive");
    bed.box.lo = Vec3(0.0, 0.0, 0.0);
    bed.box.hi = Vec3(o.extent_x, o.extent_y, 0.0);
    bed.box.periodic = {o.periodic, o.periodic, false};
    if (!o.powder && !(o.substrate_thickness > 0.0))
      throw UsageError("--powder none needs a substrate: --substrate-thickness must be positive");
    if (o.substrate_thickness > 0.0 || o.substrate_spacing != 0.0) {
      res.substrate_spacing = lattice_spacing(o);
      floor = make_substrate(bed.box, o.substrate_thickness, res.substrate_spacing, o.density, o.temperature);
      res.substrate_particles = floor.size();
    }
    for (std::size_t i = 0; i < floor.size(); ++i) floor_z = std::min(floor_z, floor.position[i].z() - floor.radius[i]);
    bed.box.lo.z() = floor_z;
    bed.layer.index = 1;
    bed.layer.thickness = o.powder ? o.layer_thickness : 0.0;
    bed.layer.substrate_top = 0.0;
    bed.layer.top = bed.layer.thickness;
    layer_bottom = 0.0;
    surface = 0.0;
  }
  if (!o.powder) {
    // The substrate alone: no powder, no packing figures (the layer is empty).
    bed.particles = std::move(floor);
    bed.box.hi.z() = 0.0;  // the top of the top row
    res.metrics.count = bed.particles.size();
    res.metrics.surface = bed.layer.top;
    return res;
  }
  const Vec3 len = bed.box.hi - bed.box.lo;

  // How many: fill from the floor's mean surface to the layer top plus the overfill.
  std::size_t n = o.count;
  const double mean_volume = std::numbers::pi / 6.0 * o.psd.number_moment(3);
  if (n == 0) {
    const double height = bed.layer.top + o.overfill * o.layer_thickness - surface;
    if (height > 0.0) n = std::size_t(std::ceil(len.x() * len.y() * height * o.fill_packing / mean_volume));
  }
  if (n == 0) throw Error("nothing to deposit: the previous bed already reaches above the new layer top");
  if (n > 100'000'000) throw UsageError("deposit: " + std::to_string(n) + " particles is more than 1e8");
  std::mt19937_64 rng(o.seed);
  res.diameters = o.psd.sample(n, rng);

  const auto start = std::chrono::steady_clock::now();
  const std::clock_t cpu_start = std::clock();
  std::vector<Vec3> pos, vel;
  if (o.method == DepositMethod::geometric) {
    GeometricStats stats;
    pos = drop_and_roll(floor, bed.box, floor_z, res.diameters, o.seed + 1, &stats, &o.checkpoint);
    res.stuck = stats.stuck;
  } else {
    DemOutcome dem = sediment(floor, bed.box, floor_z, res.diameters, o.density, o.dem, o.seed + 1, &o.checkpoint);
    pos = std::move(dem.position);
    vel = std::move(dem.velocity);
    res.dt = dem.dt;
    res.rayleigh_time = dem.rayleigh_time;
    res.steps = dem.steps;
    res.settled = dem.settled;
    res.bytes_per_particle = dem.bytes_per_particle;
    res.asleep = dem.asleep, res.sleeps = dem.sleeps, res.wakes = dem.wakes;
    res.history = std::move(dem.history);
  }
  res.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  res.cpu_time = double(std::clock() - cpu_start) / CLOCKS_PER_SEC;
  res.deposited = n;

  bed.particles = std::move(floor);
  std::int64_t id = bed.particles.next_id();
  bed.particles.reserve(bed.particles.size() + n);
  for (std::size_t i = 0; i < n; ++i) {
    const double r = 0.5 * res.diameters[i];
    bed.particles.add(pos[i], r, o.density * std::numbers::pi / 6.0 * std::pow(res.diameters[i], 3), o.temperature,
                      State::powder, id++, bed.layer.index, o.species);
    if (!vel.empty()) bed.particles.velocity.back() = vel[i];
  }
  double z_hi = bed.layer.top;
  for (std::size_t i = 0; i < bed.particles.size(); ++i)
    z_hi = std::max(z_hi, bed.particles.position[i].z() + bed.particles.radius[i]);
  bed.box.hi.z() = std::max(bed.box.hi.z(), z_hi);
  if (!res.history.step.empty()) {
    io::Observable ke;
    ke.step = res.history.step;
    ke.time = res.history.time;
    ke.value = res.history.kinetic_energy;
    ke.unit = "J";
    bed.observables["kinetic_energy"] = std::move(ke);
  }
  res.metrics = bed_metrics(bed.particles, bed.box, bed.layer, layer_bottom, o.bulk_band, o.contact_tolerance, 1.5);
  return res;
}

}  // namespace lpbf::stages
