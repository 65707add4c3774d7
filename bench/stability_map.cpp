// The stability map of the trade-off atlas (docs/validation/tradeoff.md, `make -f Makefile.workflow tradeoff`):
// where each time integrator stops being trustworthy, measured rather than assumed.
//
//  thermal  explicit / implicit Euler × enthalpy / apparent heat capacity (lib/stages/thermal.*) on a 316L lattice
//           (12 × 12 × 8 cells of 20 µm, adiabatic), 12 W into the 3 × 3 top-centre cells for 0.4 ms, then 0.6 ms
//           of relaxation. Per Δt / Δt_crit (Δt_crit = min_i C_i / Σ_j G_ij, the explicit bound; an explicit run
//           above it is forced through SolverOptions::safety): the energy error |E_stored − E_source| / E_source
//           (exact for enthalpy in exact arithmetic; apparent heat capacity loses the latent heat a step jumps
//           over), the maximum temperature, its error against the finest explicit enthalpy run (Δt_crit / 20),
//           and whether the run diverged (the solver's guard threw: the tool would have written nothing). The
//           explicit scheme also with the local bound (thermal::LocalBound), its Δt the local bound of the moment
//           times the ratio.
//  dem      sedimentation of 150 particles of 316L 15–45 µm on a bare plate (lib/stages/deposit_dem.cpp) for
//           a fixed 20 ms, per Δt / Δt_Rayleigh and softened Young's modulus: the largest overlap / smaller
//           diameter, the kinetic energy per particle at the end, and whether the blow-up guard stopped it.
//
// Usage: stability_map THERMAL.csv DEM.csv          (about a minute on the 2-core box)
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "physics/contact_hertz_mindlin.hpp"
#include "physics/material.hpp"
#include "physics/psd.hpp"
#include "stages/deposit.hpp"
#include "stages/scan.hpp"
#include "stages/thermal.hpp"
#include "support/lattice_network.hpp"


using namespace lpbf;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

struct ThermalRun {
  double energy_error = NAN, max_temperature = NAN, wall = 0.0;
  long steps = 0;
  bool diverged = false;
};

// local: the explicit scheme with the local bound (thermal::LocalBound), each step `ratio` times the bound of the
// moment (safety = ratio); otherwise a fixed step of `ratio` times the table bound.
ThermalRun run_thermal(const thermal::Network& net, const thermal::Properties& props, thermal::Scheme scheme,
                       thermal::Latent latent, double ratio, const std::vector<double>& heat, double t_heat,
                       double t_end, bool local = false) {
  thermal::SolverOptions o;
  o.scheme = scheme;
  o.latent = latent;
  o.safety = 1.0;
  const double bound = thermal::Solver(net, props, std::vector<double>(net.size(), 303.0), o).stable_time_step();
  o.safety = local ? ratio : std::max(1.0, ratio);  // the explicit scheme forced past its bound (the tools refuse this)
  o.local_bound = local;
  thermal::Solver s(net, props, std::vector<double>(net.size(), 303.0), o);
  const double dt_fixed = ratio * bound;
  const std::vector<double> none;
  ThermalRun r;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    double tmax = 0.0;
    while (s.time() < t_end * (1 - 1e-12)) {
      // Steps end on the heating's end and the run's end, so every Δt sees the same source energy.
      const double t = s.time();
      const double dt = local ? s.stable_time_step() : dt_fixed;
      const double h = t < t_heat ? std::min(dt, t_heat - t) : std::min(dt, t_end - t);
      s.step(h, t < t_heat * (1 - 1e-12) ? heat : none);
      ++r.steps;
      for (double T : s.temperature()) tmax = std::max(tmax, T);
    }
    r.max_temperature = tmax;
    r.energy_error = std::abs(s.stored_energy() - s.source_energy()) / s.source_energy();
  } catch (const Error&) {
    r.diverged = true;
  }
  r.wall = seconds_since(t0);
  return r;
}

void thermal_map(const std::string& path) {
  const auto m = stages::scan_material(physics::find_material("316L"));
  const double d = 20e-6;
  const int nx = 12, ny = 12, nz = 8;
  const auto net = test::lattice_network(nx, ny, nz, d, m.density);  // the substrate's pipes and cells
  const double power = 12.0;  // W: the centre melts (Tmax ≈ 2,700 K)
  std::vector<double> heat(net.size(), 0.0);
  for (int y = nx / 2 - 1; y <= nx / 2 + 1; ++y)
    for (int x = nx / 2 - 1; x <= nx / 2 + 1; ++x) heat[static_cast<std::size_t>(((nz - 1) * ny + y) * nx + x)] = power / 9;
  const double t_heat = 0.4e-3, t_end = 1.0e-3;
  const auto ref = run_thermal(net, m.properties, thermal::Scheme::explicit_euler, thermal::Latent::enthalpy, 0.05,
                               heat, t_heat, t_end);
  std::ofstream out(path);
  out << "# thermal stability map: 316L lattice 12x12x8 x 20 um, 12 W for 0.4 ms then 0.6 ms; reference "
         "explicit enthalpy at dt/dt_crit = 0.05: Tmax "
      << ref.max_temperature << " K\n";
  out << "scheme,latent,dt_over_dt_crit,steps,diverged,energy_error,max_temperature_K,max_temperature_error,wall_s\n";
  const std::vector<double> ratios{0.1, 0.25, 0.5, 0.9, 1.0, 1.05, 1.2, 1.5, 2, 2.5, 3, 3.5, 4, 5, 10, 20, 50, 100, 300};
  for (int variant = 0; variant < 3; ++variant)  // explicit, explicit with the local bound, implicit
    for (auto latent : {thermal::Latent::enthalpy, thermal::Latent::apparent})
      for (double q : ratios) {
        const auto scheme = variant == 2 ? thermal::Scheme::implicit_euler : thermal::Scheme::explicit_euler;
        const bool local = variant == 1;
        if (variant < 2 && q > 5) continue;  // long diverged
        const auto r = run_thermal(net, m.properties, scheme, latent, q, heat, t_heat, t_end, local);
        char line[256];
        std::snprintf(line, sizeof line, "%s,%s,%g,%ld,%d,%.6g,%.6g,%.6g,%.4f\n",
                      variant == 0 ? "explicit" : variant == 1 ? "explicit-local" : "implicit",
                      latent == thermal::Latent::enthalpy ? "enthalpy" : "apparent", q, r.steps, r.diverged ? 1 : 0,
                      r.energy_error, r.max_temperature,
                      r.diverged ? NAN : std::abs(r.max_temperature - ref.max_temperature) / ref.max_temperature,
                      r.wall);
        out << line;
        std::fputs(line, stdout);
      }
}

void dem_map(const std::string& path) {
  std::ifstream in("data/powders/316L-15-45.csv");
  if (!in) throw Error("data/powders/316L-15-45.csv: cannot open (run from the checkout)");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto psd = physics::SizeDistribution::parse_csv(text, "data/powders/316L-15-45.csv");
  std::ofstream out(path);
  out << "# DEM stability map: 150 particles of 316L 15-45 um sedimenting on a bare plate for 20 ms\n";
  out << "youngs_modulus_Pa,dt_over_dt_rayleigh,steps,blew_up,max_overlap,final_ke_per_particle_J,wall_s\n";
  for (double E : {5e6, 5e7, 5e8})
    for (double q : {0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5}) {
      stages::DepositOptions o;
      o.psd = psd;
      o.method = stages::DepositMethod::dem;
      o.extent_x = o.extent_y = 0.2e-3;
      o.substrate_thickness = 0.0;
      o.count = 150;
      o.seed = 3;
      o.dem.contact.youngs_modulus = E;
      o.dem.force = true;
      const double tr = physics::rayleigh_time(0.5 * psd.min_diameter(), o.density, E, o.dem.contact.poisson_ratio);
      o.dem.dt = q * tr;
      o.dem.steps = static_cast<std::int64_t>(std::ceil(20e-3 / o.dem.dt));
      o.dem.history_every = std::max<std::int64_t>(1, o.dem.steps / 20);
      const auto t0 = std::chrono::steady_clock::now();
      bool blew = false;
      double overlap = NAN, ke = NAN;
      try {
        const auto r = stages::deposit(nullptr, o);
        overlap = r.metrics.max_overlap;
        ke = r.history.kinetic_energy.empty() ? NAN : r.history.kinetic_energy.back() / double(r.deposited);
      } catch (const Error&) {
        blew = true;
      }
      char line[256];
      std::snprintf(line, sizeof line, "%g,%g,%lld,%d,%.6g,%.6g,%.3f\n", E, q, static_cast<long long>(o.dem.steps),
                    blew ? 1 : 0, overlap, ke, seconds_since(t0));
      out << line;
      std::fputs(line, stdout);
    }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: stability_map THERMAL.csv DEM.csv\n");
    return 2;
  }
  try {
    thermal_map(argv[1]);
    dem_map(argv[2]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "stability_map: %s\n", e.what());
    return 1;
  }
  return 0;
}
