// Where the laser's power goes in a bed (lpbf-scan). The beam's lateral profile is integrated over square columns
// of the bed (thermal::SurfaceGrid; the column sum is normalised so a beam inside the bed delivers exactly P), and
// each column absorbs according to what the beam meets there:
//  - powder (the column is covered by unmelted powder of the current layer: a powder particle's disc, widened by
//    a quarter of the median diameter so the small gaps of a random layer count as powder): Gusarov et al.
//    2009's layer, J. Heat Transfer 131:072101. In each such column the fraction q(0) − q(λ) is absorbed by the
//    unmelted layer particles covering it, shared by their depth shares q(ξ_top) − q(ξ_bottom) (the column's
//    depth profile), and q(λ) by the dense particle under the layer, if there is one within a layer's thickness of
//    the layer's bottom (beside the part the layer lies on older loose powder: the layer keeps q(λ), and the
//    column's melt becomes its dense surface);
//  - dense (the powder has melted, or there is none: a bare plate, a consolidated layer): the surface absorptivity
//    A of the dense solid or melt (material file `optical.absorptivity`, about 0.3–0.4 for flat 316L at 1.06 µm,
//    Boley et al. 2016, Appl. Opt. 55:6496), absorbed by the highest dense particle of the column.
// Light the melt reflects (the share 1 − A of a dense column's power under a powder layer) may be caught by the
// unmelted powder around the pool (`capture_reflection`, lpbf-scan --melt-reflection captured): the melt of the
// layer's powder lies (1 − φ) L below the powder's top (L the layer's thickness, φ its solid fraction), so the pool
// is a trench in the layer and its powder walls catch part of what the melt reflects, which the powder absorbs
// (Gusarov's q(0)) where it stands. Single bounce, the melt a Lambertian reflector: along each of N directions
// from the reflecting column, the first powder column at distance d is a wall of height H = (1 − φ) L and catches
// the share (1/N) H²/(d² + H²) (a point's view factor to a ring wall of height H at radius d is H²/(d² + H²)),
// shared by that column's covering particles by their depth weights. Multiple reflection in the denuded zone is why a
// powder layer absorbs more than a bare plate (Boley, Khairallah & Rubenchik 2015, Appl. Opt. 54:2477; measured on
// 316L: Trapp et al. 2017, Appl. Mater. Today 9:341). A bare plate has no walls: nothing changes there. Off by
// default: on 14 powder tracks it raised the absorbed fraction by about 12 % but the widths by 4 % on average, and
// tripled the scan's cost (docs/validation/meltpool.md).
// The surface-Gaussian source puts A_powder (default: Gusarov's q(0) of the layer, so both sources absorb the same on
// fresh powder) on the top particle of powder columns instead of the volumetric share.
// Profiles: Gusarov Q₀(r) = 3P/(πR²)(1 − r²/R²)² (support R); Gaussian 2P/(πw²) exp(−2r²/w²) (cut at 2.5 w).
// Pure: no I/O.
#pragma once
#include <cstdint>
#include <vector>

#include "io/scan_path.hpp"
#include "io/stage_file.hpp"
#include "physics/gusarov.hpp"
#include "stages/thermal.hpp"

namespace lpbf::stages {

enum class SourceModel { gusarov, surface_gaussian };

struct HeatSourceOptions {
  SourceModel model = SourceModel::gusarov;
  double radius = 30e-6;              // m: Gusarov's R, or the Gaussian's 1/e² radius w
  double dense_absorptivity = 0.3;    // A of dense solid and melt
  double powder_absorptivity = -1.0;  // surface Gaussian on powder; < 0: Gusarov's q(0)
  double reflectivity = 0.7;          // Gusarov's ρ
  double extinction = 0.0;            // β, 1/m; <= 0: 1.5 (1 − ε)/(ε d₃₂) from the layer
  bool collapse_melt = false;         // molten powder has flowed onto the dense surface under it, which absorbs
  bool capture_reflection = false;    // the powder around the pool catches what the melt reflects (above; with
                                      // collapse_melt only: the trench is the collapsed melt's)
};

// What one step's beam delivered (W).
struct StepAbsorption {
  double delivered = 0.0;           // P times the share of the beam that falls on the bed
  double powder = 0.0, substrate = 0.0, dense = 0.0;  // absorbed in the layer, under it (q(λ)), on dense surface
  double captured = 0.0;            // of `powder`: reflected by the melt, caught by the powder around the pool
  double powder_share = 0.0;        // fraction of the delivered power that fell on powder columns
  double absorbed() const { return powder + substrate + dense; }
};

class HeatSource {
 public:
  // `network`'s exposed surface follows the melt when it collapses (BedNetwork::expose).
  HeatSource(const Particles& particles, thermal::BedNetwork& network, const HeatSourceOptions& options);

  // Adds the absorbed power (W) of the beam centred at c with power P into Q and appends every particle it
  // gave power to (once) to `receivers`.
  StepAbsorption deposit(const io::Vec2& c, double P, std::vector<double>& Q, std::vector<std::uint32_t>& receivers);

  // Particle i (of any state) has just melted: a layer particle stops scattering (its columns turn dense where no
  // other unmelted powder covers them), and its melt is a dense surface that may now be the highest in its columns.
  void melted(std::uint32_t i);

  double absorptance() const { return q0_; }       // Gusarov q(0) of the layer (0 without a layer)
  double substrate_share() const { return qL_; }   // q(λ)
  double extinction() const { return beta_; }      // 1/m
  double optical_thickness() const { return lambda_; }
  double porosity() const { return porosity_; }
  double reach() const;                             // m, radius of the beam's support
  // The lowest a column's dense top may lie and still be the layer's substrate (absorb under the layer): one layer
  // thickness under the layer's bottom. No particle deeper receives the beam.
  double substrate_reach() const { return bn_.layer_top - 2.0 * bn_.layer_thickness; }
  double wall_height() const { return wall_height_; }  // m, H = (1 − φ) L of the reflection's capture (0: off)

  // What melting has changed (the powder cover, the dense tops, the weights), for a scan's checkpoint
  // (core/bytes.hpp); the rest is made again from the same bed and options.
  template <class Archive>
  void transfer(Archive& a) {
    a.label("heat source");
    const std::size_t cover = powder_cover_.size(), columns = dense_top_.size(), particles = weight_.size();
    a.list(powder_cover_), a.list(dense_top_), a.list(dense_height_), a.list(weight_);
    if constexpr (Archive::reading)
      if (powder_cover_.size() != cover || dense_top_.size() != columns || dense_height_.size() != columns ||
          weight_.size() != particles)
        a.fail("its heat source belongs to another bed");
  }

 private:
  double profile(double r2) const;  // intensity at r² of a beam of unit power (the column sums normalise it)
  // Column col's unmelted layer particles absorb `power` (W) by their depth weights (its top particle when none
  // has a weight); returns what was given.
  template <class Give>
  double into_layer(std::size_t col, double power, Give&& give) const;
  // The melt of dense column col reflects `reflected` (W): the powder walls around it catch their view factor's
  // share of it and absorb q(0) of that; returns the power absorbed.
  template <class Give>
  double capture(std::size_t col, double reflected, Give&& give) const;

  const Particles& p_;
  thermal::BedNetwork& bn_;
  const thermal::SurfaceGrid& grid_;
  HeatSourceOptions o_;
  physics::GusarovLayer optics_{};
  double q0_ = 0.0, qL_ = 0.0, beta_ = 0.0, lambda_ = 0.0, porosity_ = 0.0, dilation_ = 0.0, wall_height_ = 0.0;
  bool has_layer_ = false;
  std::vector<std::uint16_t> powder_cover_;      // per column: unmelted layer particles covering it
  std::vector<std::int64_t> dense_top_;          // per column: highest dense particle (updated as particles melt)
  std::vector<double> dense_height_;
  std::vector<std::uint8_t> no_substrate_;      // per column: its dense material lay beyond the layer's reach
  std::vector<double> weight_;                   // per particle: Δq_i of an unmelted layer particle, else 0
  std::vector<std::uint32_t> cover_start_, cover_particle_;  // per column: the layer particles covering it
  std::vector<std::uint8_t> mark_;               // receivers already listed
  std::vector<double> column_power_;             // scratch: per visited column, I_c
  std::vector<std::int64_t> column_index_;
};

}  // namespace lpbf::stages
