// Surface-temperature map through VTK's image pipeline (vtkImageData + vtkPNGWriter); see surface_png.hpp.
#include "render/surface_png.hpp"

#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGWriter.h>
#include <vtkUnsignedCharArray.h>
#include <vtkPointData.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

namespace lpbf::render {
namespace {

using RGB = std::array<unsigned char, 3>;

// Inferno (matplotlib's perceptually uniform map, van der Walt & Smith 2015; sampled every 0.1): black - purple -
// orange - pale yellow, monotone in lightness, so a grey print and colour-blind readers keep the order.
RGB colour(double u) {
  static const unsigned char stops[11][3] = {{0, 0, 4},      {22, 11, 57},   {66, 10, 104},  {106, 23, 110},
                                             {147, 38, 103}, {188, 55, 84},  {221, 81, 58},  {243, 120, 25},
                                             {252, 165, 10}, {246, 215, 70}, {252, 255, 164}};
  u = std::clamp(u, 0.0, 1.0);
  const double x = u * 10.0;
  const int k = std::min(9, static_cast<int>(x));
  const double f = x - k;
  RGB c;
  for (int i = 0; i < 3; ++i)
    c[static_cast<std::size_t>(i)] =
        static_cast<unsigned char>(stops[k][i] + f * (stops[k + 1][i] - stops[k][i]) + 0.5);
  return c;
}

// The scale bar's length: 1, 2 or 5 × 10^k µm, the largest at most a fifth of the map's width.
double scale_bar_length(double map_width) {
  const double target = map_width / 5.0;
  double best = 1e-6;
  for (double decade = 1e-6; decade <= 1.0; decade *= 10.0)
    for (double m : {1.0, 2.0, 5.0})
      if (m * decade <= target) best = m * decade;
  return best;
}

// 3x5 bitmap digits, '.', '-', 'K', ' ' for the colour bar labels.
const char* glyph(char ch) {
  switch (ch) {
    case '0': return "111101101101111";
    case '1': return "010110010010111";
    case '2': return "111001111100111";
    case '3': return "111001111001111";
    case '4': return "101101111001001";
    case '5': return "111100111001111";
    case '6': return "111100111101111";
    case '7': return "111001010010010";
    case '8': return "111101111101111";
    case '9': return "111101111001111";
    case '.': return "000000000000010";
    case '-': return "000000111000000";
    case 'K': return "101110100110101";
    case 'm': return "000000111111101";
    case 'u': return "000000101101111";
    default: return "000000000000000";
  }
}

struct Canvas {
  int w, h;
  std::vector<unsigned char> rgb;
  Canvas(int w_, int h_) : w(w_), h(h_), rgb(static_cast<std::size_t>(w_) * h_ * 3, 255) {}
  void set(int x, int y, RGB c) {  // y down from the top
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    const std::size_t o = (static_cast<std::size_t>(h - 1 - y) * w + x) * 3;  // VTK images start at the bottom
    rgb[o] = c[0];
    rgb[o + 1] = c[1];
    rgb[o + 2] = c[2];
  }
  void text(int x, int y, const std::string& s, int scale, RGB c) {
    for (char ch : s) {
      const char* g = glyph(ch);
      for (int r = 0; r < 5; ++r)
        for (int q = 0; q < 3; ++q)
          if (g[r * 3 + q] == '1')
            for (int a = 0; a < scale; ++a)
              for (int b = 0; b < scale; ++b) set(x + q * scale + a, y + r * scale + b, c);
      x += 4 * scale;
    }
  }
};

}  // namespace

void write_surface_temperature_png(const std::filesystem::path& path, const Particles& p, const Vec3& lo,
                                   const Vec3& hi, const SurfacePngOptions& o) {
  if (p.empty()) throw Error("surface map " + path.string() + ": no particles");
  const double lx = hi.x() - lo.x(), ly = hi.y() - lo.y();
  if (!(lx > 0.0 && ly > 0.0)) throw Error("surface map " + path.string() + ": empty domain");
  const int mw = std::max(16, o.width);
  const int mh = std::max(8, static_cast<int>(std::lround(mw * ly / lx)));
  const double px = lx / mw;
  // Rasterise: highest sphere surface per pixel.
  std::vector<double> height(static_cast<std::size_t>(mw) * mh, -std::numeric_limits<double>::infinity());
  std::vector<double> temp(height.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec3& x = p.position[i];
    const double r = p.radius[i];
    const int i0 = std::max(0, static_cast<int>((x.x() - r - lo.x()) / px));
    const int i1 = std::min(mw - 1, static_cast<int>((x.x() + r - lo.x()) / px));
    const int j0 = std::max(0, static_cast<int>((x.y() - r - lo.y()) / px));
    const int j1 = std::min(mh - 1, static_cast<int>((x.y() + r - lo.y()) / px));
    for (int j = j0; j <= j1; ++j)
      for (int k = i0; k <= i1; ++k) {
        const double dx = lo.x() + (k + 0.5) * px - x.x(), dy = lo.y() + (j + 0.5) * px - x.y();
        const double s = r * r - dx * dx - dy * dy;
        if (s < 0.0) continue;
        const double z = x.z() + std::sqrt(s);
        const std::size_t c = static_cast<std::size_t>(j) * mw + k;
        if (z > height[c]) {
          height[c] = z;
          temp[c] = p.temperature[i];
        }
      }
  }
  double tmin = o.t_min, tmax = o.t_max;
  if (!(tmax > tmin)) {
    tmin = std::numeric_limits<double>::infinity();
    tmax = -tmin;
    for (double t : temp)
      if (std::isfinite(t)) {
        tmin = std::min(tmin, t);
        tmax = std::max(tmax, t);
      }
    if (!(tmax > tmin)) tmax = tmin + 1.0;
  }
  const int margin = 12, bar_w = 24, label_w = 90, scale_row = 16;
  const int W = mw + 2 * margin + bar_w + label_w, H = std::max(mh, 160) + 2 * margin + scale_row;
  Canvas cv(W, H);
  // Map; y up in the bed is up in the picture.
  for (int j = 0; j < mh; ++j)
    for (int k = 0; k < mw; ++k) {
      const double t = temp[static_cast<std::size_t>(j) * mw + k];
      RGB c = std::isfinite(t) ? colour((t - tmin) / (tmax - tmin)) : RGB{150, 150, 150};  // no particle: grey
      if (o.melt_contour > 0.0 && std::isfinite(t) && k + 1 < mw && j + 1 < mh) {
        const double tr = temp[static_cast<std::size_t>(j) * mw + k + 1];
        const double tu = temp[static_cast<std::size_t>(j + 1) * mw + k];
        if ((std::isfinite(tr) && (t >= o.melt_contour) != (tr >= o.melt_contour)) ||
            (std::isfinite(tu) && (t >= o.melt_contour) != (tu >= o.melt_contour)))
          c = RGB{0, 200, 255};  // cyan: apart from every colour of the map
      }
      cv.set(margin + k, margin + (mh - 1 - j), c);
    }
  // Colour bar with five labelled ticks.
  const int bx = mw + 2 * margin, bh = H - 2 * margin - scale_row;
  for (int y = 0; y < bh; ++y) {
    const RGB c = colour(1.0 - static_cast<double>(y) / (bh - 1));
    for (int x = 0; x < bar_w; ++x) cv.set(bx + x, margin + y, c);
  }
  for (int t = 0; t <= 4; ++t) {
    const double value = tmin + (tmax - tmin) * t / 4.0;
    const int y = margin + static_cast<int>((bh - 1) * (1.0 - t / 4.0));
    for (int x = 0; x < 5; ++x) cv.set(bx + bar_w + x, y, RGB{0, 0, 0});
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.0fK", value);
    cv.text(bx + bar_w + 8, std::clamp(y - 5, 0, H - 10), buf, 2, RGB{0, 0, 0});
  }
  // Scale bar under the map's lower left corner, labelled with its length.
  const double bar_m = scale_bar_length(lx);
  const int bar_px = static_cast<int>(std::lround(bar_m / px));
  for (int x = 0; x < bar_px; ++x)
    for (int y = 0; y < 3; ++y) cv.set(margin + x, margin + mh + 6 + y, RGB{0, 0, 0});
  char label[32];
  if (bar_m >= 1e-3)
    std::snprintf(label, sizeof label, "%gmm", bar_m * 1e3);
  else
    std::snprintf(label, sizeof label, "%gum", bar_m * 1e6);
  cv.text(margin + bar_px + 8, margin + mh + 3, label, 2, RGB{0, 0, 0});

  vtkNew<vtkImageData> image;
  image->SetDimensions(W, H, 1);
  vtkNew<vtkUnsignedCharArray> scalars;
  scalars->SetNumberOfComponents(3);
  scalars->SetNumberOfTuples(static_cast<vtkIdType>(W) * H);
  std::copy(cv.rgb.begin(), cv.rgb.end(), scalars->GetPointer(0));
  scalars->SetName("rgb");
  image->GetPointData()->SetScalars(scalars);
  AtomicFile out(path);
  vtkNew<vtkPNGWriter> writer;
  writer->SetFileName(out.temp_path().c_str());
  writer->SetInputData(image);
  writer->Write();
  if (writer->GetErrorCode() != 0) throw Error("could not write " + path.string());
  out.commit();
}

}  // namespace lpbf::render
