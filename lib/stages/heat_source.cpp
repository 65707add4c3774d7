// The laser's absorption in a bed; see heat_source.hpp for the model and its sources.
#include "stages/heat_source.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

namespace lpbf::stages {

namespace {
constexpr double pi = std::numbers::pi;
constexpr double gaussian_cut = 2.5;  // the Gaussian is integrated to 2.5 w (exp(-12.5) = 4e-6 of the peak)
// The reflection's capture: directions around a reflecting column, and how far a wall is looked for (in wall heights:
// a wall 8 H away catches H²/(65 H²) = 1.5 % of its direction's share).
constexpr int capture_directions = 16;
constexpr double capture_reach = 8.0;
// The unit vectors of those directions, (k + ½) 2π/16.
const std::array<std::array<double, 2>, capture_directions>& capture_rays() {
  static const auto rays = [] {
    std::array<std::array<double, 2>, capture_directions> r{};
    for (int k = 0; k < capture_directions; ++k) {
      const double phi = 2.0 * pi * (k + 0.5) / capture_directions;
      r[static_cast<std::size_t>(k)] = {std::cos(phi), std::sin(phi)};
    }
    return r;
  }();
  return rays;
}
}  // namespace

HeatSource::HeatSource(const Particles& p, thermal::BedNetwork& bn, const HeatSourceOptions& o)
    : p_(p), bn_(bn), grid_(bn.surface), o_(o) {
  const std::size_t n = p.size();
  const double thickness = bn.layer_thickness, top = bn.layer_top;
  porosity_ = 1.0 - bn.solid_fraction;
  has_layer_ = thickness > 0.0 && bn.layer_particles > 0;
  beta_ = o.extinction > 0.0 ? o.extinction : physics::gusarov_extinction_coefficient(porosity_, bn.d32);
  lambda_ = has_layer_ ? beta_ * thickness : 0.0;
  optics_ = {o.reflectivity, lambda_};
  q0_ = has_layer_ ? physics::gusarov_absorptance(optics_) : 0.0;
  qL_ = has_layer_ ? physics::gusarov_substrate_share(optics_) : 0.0;
  if (o_.powder_absorptivity < 0.0) o_.powder_absorptivity = q0_;
  if (o_.capture_reflection && o_.collapse_melt && has_layer_) wall_height_ = (1.0 - bn.solid_fraction) * thickness;

  const std::size_t nc = grid_.size();
  powder_cover_.assign(nc, 0);
  dense_top_ = grid_.dense_top;
  dense_height_ = grid_.dense_height;
  // Where a column's highest dense particle lies more than a layer below the layer's bottom (beside the part, the
  // loose powder of the layers before lies on the plate), the beam that passes the layer meets more powder, not a
  // dense surface: the column has no absorber under the layer (the layer keeps Gusarov's q(λ)), and its own melt
  // becomes its dense top (melted()).
  if (has_layer_) {
    const double reach = substrate_reach();
    no_substrate_.assign(nc, 0);
    for (std::size_t c = 0; c < nc; ++c)
      if (dense_top_[c] >= 0 && dense_height_[c] < reach) {
        dense_top_[c] = -1;
        dense_height_[c] = -std::numeric_limits<double>::infinity();
        no_substrate_[c] = 1;
      }
  }

  // Unmelted layer powder: depth weights and the columns each covers (CSR by column).
  weight_.assign(n, 0.0);
  dilation_ = 0.25 * bn.d50;
  std::vector<std::uint32_t> count(nc + 1, 0);
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;  // (column, particle)
  if (has_layer_) {
    for (std::size_t i = 0; i < n; ++i) {
      if (!bn.in_layer[i] || p.state[i] != State::powder) continue;
      const Vec3& x = p.position[i];
      const double r = p.radius[i];
      const double xi_top = beta_ * std::clamp(top - (x.z() + r), 0.0, thickness);
      const double xi_bot = beta_ * std::clamp(top - (x.z() - r), 0.0, thickness);
      weight_[i] = physics::gusarov_flux(optics_, xi_top) - physics::gusarov_flux(optics_, xi_bot);
      if (!(weight_[i] > 0.0)) {
        weight_[i] = 0.0;
        continue;
      }
      grid_.for_columns_within(x.x(), x.y(), r + dilation_, [&](std::int64_t c, double, double) {
        if (c < 0) return;
        pairs.emplace_back(static_cast<std::uint32_t>(c), static_cast<std::uint32_t>(i));
        ++count[static_cast<std::size_t>(c) + 1];
      });
    }
  }
  for (std::size_t c = 0; c < nc; ++c) {
    powder_cover_[c] = static_cast<std::uint16_t>(std::min<std::uint32_t>(count[c + 1], 65535));
    count[c + 1] += count[c];
  }
  cover_start_ = count;
  cover_particle_.resize(pairs.size());
  for (const auto& [c, i] : pairs) cover_particle_[count[c]++] = i;
  mark_.assign(n, 0);
}

double HeatSource::reach() const {
  return o_.model == SourceModel::gusarov ? o_.radius : gaussian_cut * o_.radius;
}

double HeatSource::profile(double r2) const {
  const double R2 = o_.radius * o_.radius;
  if (o_.model == SourceModel::gusarov) return physics::gusarov_lateral_profile(1.0, o_.radius, std::sqrt(r2));
  return r2 > gaussian_cut * gaussian_cut * R2 ? 0.0 : std::exp(-2.0 * r2 / R2);
}

void HeatSource::melted(std::uint32_t i) {
  const Vec3& x = p_.position[i];
  const double r = p_.radius[i];
  const double cover = std::max(r, grid_.half_diagonal());
  // The dense top of a column without substrate (over every column the particle covers as powder), or of every
  // column the melt does not collapse in (under its disc): the highest melted particle.
  grid_.for_columns_within(x.x(), x.y(), std::max(cover, r + dilation_), [&](std::int64_t c, double dx, double dy) {
    if (c < 0) return;
    const auto cc = static_cast<std::size_t>(c);
    const bool deep = !no_substrate_.empty() && no_substrate_[cc];
    if (!deep && (o_.collapse_melt || dx * dx + dy * dy > cover * cover)) return;
    const double h = thermal::sphere_height(p_, i, dx, dy);
    if (h > dense_height_[cc]) {
      dense_height_[cc] = h;
      dense_top_[cc] = i;
    }
  });
  if (weight_[i] > 0.0) {
    weight_[i] = 0.0;
    grid_.for_columns_within(x.x(), x.y(), r + dilation_, [&](std::int64_t c, double, double) {
      if (c < 0 || powder_cover_[static_cast<std::size_t>(c)] == 0) return;
      // Collapsed melt: a column whose powder has all melted exposes its absorber, the dense top, which then also
      // radiates and evaporates.
      if (--powder_cover_[static_cast<std::size_t>(c)] == 0 && o_.collapse_melt && dense_top_[static_cast<std::size_t>(c)] >= 0)
        bn_.expose(c, static_cast<std::uint32_t>(dense_top_[static_cast<std::size_t>(c)]));
    });
  }
  if (o_.collapse_melt) {
    // The melt has collapsed onto the dense top, which stays the absorber; and a column whose top particle (the
    // one the beam sees) has melted is melt from then on, whatever unmelted powder lies under it (the liquid runs
    // into the gaps and engulfs it).
    grid_.for_columns_within(x.x(), x.y(), cover, [&](std::int64_t c, double, double) {
      if (c < 0 || grid_.top[static_cast<std::size_t>(c)] != static_cast<std::int64_t>(i)) return;
      auto& count = powder_cover_[static_cast<std::size_t>(c)];
      if (count == 0) return;
      count = 0;
      if (dense_top_[static_cast<std::size_t>(c)] >= 0)
        bn_.expose(c, static_cast<std::uint32_t>(dense_top_[static_cast<std::size_t>(c)]));
    });
  }
}

template <class Give>
double HeatSource::into_layer(std::size_t col, double power, Give&& give) const {
  double sum = 0.0;
  for (std::uint32_t e = cover_start_[col]; e < cover_start_[col + 1]; ++e) sum += weight_[cover_particle_[e]];
  if (!(sum > 0.0)) return give(grid_.top[col], power);
  double given = 0.0;
  for (std::uint32_t e = cover_start_[col]; e < cover_start_[col + 1]; ++e) {
    const std::uint32_t q = cover_particle_[e];
    if (weight_[q] > 0.0) given += give(q, power * weight_[q] / sum);
  }
  return given;
}

template <class Give>
double HeatSource::capture(std::size_t col, double reflected, Give&& give) const {
  const double H = wall_height_, H2 = H * H, reach = capture_reach * H;
  const double step = 0.25 * std::min(grid_.cell_x, grid_.cell_y);
  const int ci = static_cast<int>(col % static_cast<std::size_t>(grid_.nx));
  const int cj = static_cast<int>(col / static_cast<std::size_t>(grid_.nx));
  const double x0 = grid_.centre_x(ci), y0 = grid_.centre_y(cj);
  double absorbed = 0.0;
  for (const auto& [ux, uy] : capture_rays()) {
    for (double d = step; d <= reach; d += step) {
      const std::int64_t at = grid_.column_at(x0 + d * ux, y0 + d * uy);
      if (at < 0) break;  // off the bed: the light leaves
      const auto c = static_cast<std::size_t>(at);
      if (powder_cover_[c] == 0) continue;
      absorbed += into_layer(c, reflected * q0_ * H2 / (d * d + H2) / capture_directions, give);
      break;
    }
  }
  return absorbed;
}

StepAbsorption HeatSource::deposit(const io::Vec2& c, double P, std::vector<double>& Q,
                                   std::vector<std::uint32_t>& receivers) {
  StepAbsorption a;
  if (!(P > 0.0)) return a;
  auto give = [&](std::int64_t i, double w) {
    if (i < 0 || !(w > 0.0)) return 0.0;
    const auto k = static_cast<std::size_t>(i);
    if (!mark_[k]) {
      mark_[k] = 1;
      receivers.push_back(static_cast<std::uint32_t>(k));
    }
    Q[k] += w;
    return w;
  };
  // Column integrals of the profile, normalised over the whole disc (also the part off the bed).
  column_index_.clear();
  column_power_.clear();
  double total = 0.0;
  grid_.for_columns_within(c.x(), c.y(), reach(), [&](std::int64_t col, double dx, double dy) {
    const double w = profile(dx * dx + dy * dy);
    total += w;
    if (col >= 0 && w > 0.0) {
      column_index_.push_back(col);
      column_power_.push_back(w);
    }
  });
  if (!(total > 0.0)) return a;
  const double scale = P / total;
  const bool gusarov = o_.model == SourceModel::gusarov;
  for (std::size_t k = 0; k < column_index_.size(); ++k) {
    const auto col = static_cast<std::size_t>(column_index_[k]);
    const double I = column_power_[k] * scale;
    a.delivered += I;
    if (!(has_layer_ && powder_cover_[col] > 0)) {
      a.dense += give(dense_top_[col], I * o_.dense_absorptivity);
      if (wall_height_ > 0.0) {
        const double caught = capture(col, I * (1.0 - o_.dense_absorptivity), give);
        a.captured += caught;
        a.powder += caught;
      }
      continue;
    }
    a.powder_share += I;
    if (!gusarov) {
      a.powder += give(grid_.top[col], I * o_.powder_absorptivity);
      continue;
    }
    // Gusarov: q(λ) to the dense particle under the layer (the layer takes it where there is none), q(0) - q(λ)
    // shared by the unmelted particles covering the column by their depth shares.
    double layer = I * (q0_ - qL_);
    const double sub = give(dense_top_[col], I * qL_);
    a.substrate += sub;
    if (sub == 0.0) layer += I * qL_;
    a.powder += into_layer(col, layer, give);
  }
  for (auto i : receivers) mark_[i] = 0;
  if (a.delivered > 0.0) a.powder_share /= a.delivered;
  return a;
}

}  // namespace lpbf::stages
