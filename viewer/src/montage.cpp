// Every level's error map in one image, on the session's colour scale: a grid of square panels
// separated by gaps, and one scalar bar on the right.
#include "vtk_scene.h"

#include <fmt/format.h>

#include <algorithm>

namespace meshlod {

namespace {

constexpr int gap = 8;             // pixels between and around the panels
constexpr int legend_width = 200;  // pixels, right of the panels
constexpr int scale_ticks = 5;
constexpr double light_text[3] = {0.95, 0.95, 0.95};
constexpr double dark_text[3] = {0.1, 0.1, 0.1};

std::array<double, 3> fraction(const std::array<uint8_t, 3>& rgb) {
  return {rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0};
}

}  // namespace

RenderedImage render_montage(const ViewerSession& session, const MontageOptions& options) {
  if (session.levels.empty()) throw UsageError("", "no level to show");
  if (options.panel_size < 64 || options.panel_size > 4096)
    throw UsageError("", "the montage panel size must be from 64 to 4096");
  const int count = static_cast<int>(session.levels.size());
  const int columns = std::clamp(options.columns, 1, count);
  const int rows = (count + columns - 1) / columns;
  const int size = options.panel_size;
  const int width = columns * size + (columns + 1) * gap + legend_width;
  constexpr int legend_min_height = 360;  // the scalar bar's five ticks stay readable
  const int height = std::max(rows * size + (rows + 1) * gap, legend_min_height);

  auto window = detail::make_offscreen_window(width, height);
  // The window-wide renderer comes first: it clears everything to the separator colour, then each
  // panel clears its own rectangle.
  detail::make_panel(window, width, height, 0, 0, width, height, fraction(montage_separator_rgb));
  auto lookup_table = detail::make_error_lookup_table(session.range_max, session.diagonal, scale_ticks);
  auto camera = detail::make<vtkCamera>();
  const int font = std::max(11, size / 26);
  const bool on_level = session.direction == ErrorDirection::lod;
  for (int k = 0; k < count; ++k) {
    const ViewerLevel& level = session.levels[k];
    const int x = gap + (k % columns) * (size + gap), y = gap + (k / columns) * (size + gap);
    auto panel = detail::make_panel(window, width, height, x, y, size, size, fraction(montage_panel_rgb));
    // One camera for every panel (all are the same size): framed once, it shows each level alike.
    panel->SetActiveCamera(camera);
    if (k == 0) detail::frame_view(panel, camera, options.view, bounding_box(session.original));
    panel->AddActor(detail::make_error_actor(level.error, lookup_table));
    auto label = detail::make_label(light_text, font);
    label->SetInput(fmt::format("LOD {}: {} triangles\nmax {}", k + 1, level.mesh.triangles.size(),
                                detail::distance_text(level.measured.max, session.diagonal))
                        .c_str());
    panel->AddActor2D(label);
  }

  auto legend = detail::make_panel(window, width, height, width - legend_width, 0, legend_width, height,
                                   fraction(montage_separator_rgb));
  const std::string title = on_level ? "distance of each\nLOD to the original\n\nunits | % diag."
                                     : "distance of the\noriginal to each LOD\n\nunits | % diag.";
  detail::make_legend(legend, lookup_table, scale_ticks, title, dark_text, std::max(12, font));
  return detail::grab_pixels(window);
}

}  // namespace meshlod
