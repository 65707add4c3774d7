// Top view of the bed's surface temperature as a PNG with a colour bar (the paper's Fig. 2), made with VTK's
// image pipeline only: the particles are rasterised into a vtkImageData (RGB) and written by vtkPNGWriter
// (Debian's VTK 9.1 has no offscreen rendering, so nothing is rendered). Each pixel shows the temperature of
// the particle whose sphere surface is highest above that point. Colours: inferno (perceptually uniform); a
// labelled scale bar (1, 2 or 5 × 10^k µm) under the map.
#pragma once
#include <filesystem>
#include <string>

#include "particles/particles.hpp"

namespace lpbf::render {

struct SurfacePngOptions {
  int width = 900;           // pixels of the map (the colour bar is added on the right)
  double t_min = 0.0;        // K, colour scale; t_min >= t_max: the data's range
  double t_max = 0.0;
  double melt_contour = 0.0; // K: pixels at this temperature are outlined in white (0: none)
};

// Writes atomically; throws lpbf::Error naming the file.
void write_surface_temperature_png(const std::filesystem::path& path, const Particles& particles, const Vec3& lo,
                                   const Vec3& hi, const SurfacePngOptions& options);

}  // namespace lpbf::render
