// The top-view surface-temperature PNG (lib/render): size from the domain's aspect ratio plus the colour bar,
// the hottest particle drawn in the top colour of the scale, the coldest in the bottom one, the colours ordered by
// lightness (inferno: a perceptually uniform map), a scale bar of the stated length, the highest particle wins a
// pixel, and an empty bed is an error naming the file.
#include <gtest/gtest.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>

#include <filesystem>

#include "core/error.hpp"
#include "render/surface_png.hpp"
#include "support/test_support.hpp"

using namespace lpbf;

TEST(SurfacePng, writes_map_with_colour_bar_and_hottest_particle_on_top) {
  test::TempDir dir;
  Particles p;
  p.add(Vec3(25e-6, 25e-6, 0), 20e-6, 1e-12, 300.0, State::powder, 0);   // cold, left
  p.add(Vec3(75e-6, 25e-6, 0), 20e-6, 1e-12, 3000.0, State::powder, 1);  // hot, right
  p.add(Vec3(75e-6, 25e-6, -30e-6), 20e-6, 1e-12, 300.0, State::powder, 2);  // hidden below the hot one
  render::SurfacePngOptions o;
  o.width = 200;
  const auto path = dir / "s.png";
  render::write_surface_temperature_png(path, p, Vec3(0, 0, -1e-4), Vec3(100e-6, 50e-6, 1e-4), o);
  ASSERT_TRUE(std::filesystem::exists(path));
  vtkNew<vtkPNGReader> reader;
  reader->SetFileName(path.c_str());
  reader->Update();
  int dims[3];
  reader->GetOutput()->GetDimensions(dims);
  // map 200 x 100, margins 12, bar 24 + labels 90: width 200 + 24 + 24 + 90; height max(100, 160) + 24 + the
  // scale bar's row 16.
  EXPECT_EQ(dims[0], 200 + 2 * 12 + 24 + 90);
  EXPECT_EQ(dims[1], 160 + 24 + 16);
  auto pixel = [&](int x, int y_from_top) {
    auto* v = static_cast<unsigned char*>(reader->GetOutput()->GetScalarPointer(x, dims[1] - 1 - y_from_top, 0));
    return std::array<int, 3>{v[0], v[1], v[2]};
  };
  // Centres of the two visible particles (map origin at the margin; y up in the bed is up in the picture).
  const auto hot = pixel(12 + 150, 12 + 100 - 50), cold = pixel(12 + 50, 12 + 100 - 50);
  EXPECT_GT(hot[0], 240);   // inferno's pale-yellow top
  EXPECT_GT(hot[1], 240);
  EXPECT_LT(cold[0] + cold[1] + cold[2], 20);  // its black bottom
  // The colour bar's lightness (Rec. 709 luma) rises monotonically from bottom to top: no rainbow's reversals.
  const int bar_x = 200 + 2 * 12 + 12, bar_top = 12, bar_bottom = dims[1] - 12 - 16 - 1;
  double last = 1e9;
  for (int y = bar_top; y <= bar_bottom; ++y) {
    const auto c = pixel(bar_x, y);
    const double luma = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    EXPECT_LE(luma, last + 0.5) << "row " << y;
    last = luma;
  }
  // Scale bar: a 100 µm domain gets a 20 µm bar (the largest 1-2-5 length within a fifth): 40 pixels at 0.5 µm.
  int bar = 0;
  while (bar < 200 && pixel(12 + bar, 12 + 100 + 7)[0] < 50) ++bar;  // the bar's run (its label follows a gap)
  EXPECT_EQ(bar, 40);
}

TEST(SurfacePng, empty_bed_is_an_error_naming_the_file) {
  test::TempDir dir;
  try {
    render::write_surface_temperature_png(dir / "e.png", Particles{}, Vec3::Zero(), Vec3::Ones(), {});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("e.png"), std::string::npos);
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "e.png"));
}
