// Reading back what was rendered: pixels, projections, the colour map, PNG files.
#include "meshlod/viewer.h"

#include <OpenImageIO/imageio.h>

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <filesystem>

namespace meshlod {

std::array<uint8_t, 3> RenderedImage::at(int column, int row) const {
  const size_t i = (size_t(row) * width + column) * 3;
  return {rgb[i], rgb[i + 1], rgb[i + 2]};
}

std::array<double, 2> PanelProjection::pixel(const Vec3f& point) const {
  const double p[4] = {point.x(), point.y(), point.z(), 1.0};
  double clip[4] = {0, 0, 0, 0};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) clip[r] += world_to_ndc[4 * r + c] * p[c];
  const double ndc_x = clip[0] / clip[3], ndc_y = clip[1] / clip[3];
  return {x + 0.5 * (ndc_x + 1.0) * width, y + 0.5 * (1.0 - ndc_y) * height};
}

std::array<double, 3> error_colour(double t) {
  // Viridis (van der Walt and Smith, 2015) at nine evenly spaced positions: perceptually
  // uniform, monotonic in lightness, readable by colour-blind viewers and in grey.
  static constexpr double viridis[9][3] = {
      {0.267004, 0.004874, 0.329415}, {0.282623, 0.140926, 0.457517}, {0.229739, 0.322361, 0.545706},
      {0.172719, 0.448791, 0.557885}, {0.127568, 0.566949, 0.550556}, {0.157851, 0.683765, 0.501686},
      {0.369214, 0.788888, 0.382914}, {0.678489, 0.863742, 0.189503}, {0.993248, 0.906157, 0.143936}};
  const double position = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0) * 8.0;
  const int i = std::min(static_cast<int>(position), 7);
  const double f = position - i;
  return {viridis[i][0] + f * (viridis[i + 1][0] - viridis[i][0]),
          viridis[i][1] + f * (viridis[i + 1][1] - viridis[i][1]),
          viridis[i][2] + f * (viridis[i + 1][2] - viridis[i][2])};
}

void write_png(const RenderedImage& image, const std::string& path) {
  namespace fs = std::filesystem;
  // The temporary file sits beside the target (same file system, so the rename is atomic).
  const std::string temporary = path + ".tmp" + std::to_string(::getpid());
  std::unique_ptr<OIIO::ImageOutput> out = OIIO::ImageOutput::create("png");
  if (!out) throw InputError(path, "OpenImageIO has no PNG writer: " + OIIO::geterror());
  const OIIO::ImageSpec spec(image.width, image.height, 3, OIIO::TypeDesc::UINT8);
  const bool written =
      out->open(temporary, spec) && out->write_image(OIIO::TypeDesc::UINT8, image.rgb.data()) && out->close();
  if (!written) {
    const std::string why = out->geterror();
    std::error_code ignored;
    fs::remove(temporary, ignored);
    throw InputError(path, "cannot be written: " + (why.empty() ? std::string("unknown error") : why));
  }
  std::error_code error;
  fs::rename(temporary, path, error);
  if (error) {
    fs::remove(temporary, error);
    throw InputError(path, "cannot be written: " + error.message());
  }
}

}  // namespace meshlod
