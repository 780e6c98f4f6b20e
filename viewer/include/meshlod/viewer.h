// meshlod viewer: per-LOD error maps of a chain, side by side with the original, on one fixed
// colour scale, interactive or rendered off screen (screenshots and montages).
//
// The session (inputs, meshes, error maps, colour range) is plain data; VTK stays inside the
// library's .cpp files, so a program or test using this header needs no VTK include.
#pragma once

#include "meshlod/error_map.h"
#include "meshlod/metrics.h"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace meshlod {

// Where an error map is drawn: on each level, coloured by its distance to the original (where
// the level departs from it), or on the original, coloured by its distance to the level (where
// detail was lost).
enum class ErrorDirection { lod, original };

// `meshlod measure`'s statistics of one level, both directions.
struct RecordedDistances {
  DistanceStats original_to_level, level_to_original;
};

// The files a session opens.
struct ViewerInputs {
  std::string original;
  std::vector<std::string> levels;
  // Per level, the distances a chain report recorded (the same numbers `meshlod measure` gives
  // for those files); empty when unknown, and open_session measures.
  std::vector<RecordedDistances> recorded;
};

// Reads DIR/report.json as `meshlod chain` writes it: the levels are its `levels[].file`, each
// looked for in DIR first (the chain may have moved), then as recorded; the original is
// `original` when not empty, else the recorded `input.file` as recorded (relative to the
// working directory), else beside DIR. The report's measured distances are kept when every
// level has them (and the original is the recorded one). Throws InputError naming the report when it is
// unreadable or names a file that cannot be found.
ViewerInputs read_chain_directory(const std::string& dir, const std::string& original = "");

// Reads a `meshlod build` report: with --split outputs, LOD0's file is the original (the input as
// the build repaired it, which every level was measured against) and the others the levels;
// with one GLB, its MSFT_lod levels (see read_lod_asset). Files are looked for beside the report
// first, then as recorded; the recorded distances are kept. `original` replaces LOD0.
ViewerInputs read_build_report(const std::string& report, const std::string& original = "");

// The levels of one MSFT_lod GLB: LOD0 as the original, each coarser node as a level, named
// "FILE.glb#LODk". Throws InputError when the file has no MSFT_lod levels.
ViewerInputs read_lod_asset(const std::string& glb);

// What the command line names: one directory (a chain), one .json (a build report), one .glb
// with MSFT_lod, or the original then the levels (only levels when `original` is given).
ViewerInputs resolve_viewer_inputs(const std::vector<std::string>& arguments, const std::string& original = "");

struct SessionOptions {
  ErrorDirection direction = ErrorDirection::lod;
  double range_max = 0;  // top of the colour range, model units; 0: the chain's maximum
  ResampleOptions resample;
};

struct ViewerLevel {
  std::string path;
  Mesh mesh;
  ErrorMap error;          // in the session's direction
  DistanceStats measured;  // `meshlod measure`'s max/mean/RMS in the session's direction
};

struct ViewerSession {
  std::string original_path;
  Mesh original;
  double diagonal = 0;  // of the original's bounding box
  ErrorDirection direction = ErrorDirection::lod;
  double range_max = 0;  // model units, shared by every level
  std::vector<ViewerLevel> levels;
};

// Loads the original and every level (files, or "FILE.glb#LODk" levels; InputError names the bad
// one) and computes the error maps.
// Throws UsageError when there is no level or range_max is negative or not finite.
ViewerSession open_session(const ViewerInputs& inputs, const SessionOptions& options = {});

enum class ViewDirection { front, back, left, right, top, bottom, iso };
// "front", "back", ...; throws UsageError on any other name.
ViewDirection parse_view_direction(const std::string& name);

struct DisplayToggles {
  bool wireframe = false;
  bool baked_appearance = false;  // the meshes' base colour and normal textures, through VTK's PBR
  bool error_colours = true;      // off: the third panel shows the plain surface
};

struct RenderOptions {
  int width = 1800, height = 900;
  size_t level = 0;  // index into ViewerSession::levels
  ViewDirection view = ViewDirection::front;
  DisplayToggles toggles;
};

// World point to pixel for one panel of a rendered image (pixel rows counted from the top).
struct PanelProjection {
  std::array<double, 16> world_to_ndc{};    // row-major 4 x 4: the panel camera's view and projection
  int x = 0, y = 0, width = 0, height = 0;  // the panel's pixel rectangle, from the image's top left
  // Pixel coordinates (column, row) of `point`; the point may be hidden by nearer surface.
  std::array<double, 2> pixel(const Vec3f& point) const;
};

struct RenderedImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;     // 8-bit RGB, rows from the top
  PanelProjection error_panel;  // render_level's error map panel; empty in a montage
  std::array<uint8_t, 3> at(int column, int row) const;
};

// The original | level | error map panels, the overlay and the histogram, rendered off screen.
RenderedImage render_level(const ViewerSession& session, const RenderOptions& options);

struct MontageOptions {
  int panel_size = 400;  // pixels, square panels
  int columns = 4;       // at most; fewer when there are fewer levels
  ViewDirection view = ViewDirection::front;
};

// Colours the montage uses, for whoever reads it back: panels sit on their own background,
// separated (and surrounded) by gaps in the separator colour, which is also the legend's.
constexpr std::array<uint8_t, 3> montage_separator_rgb{255, 255, 255};
constexpr std::array<uint8_t, 3> montage_panel_rgb{38, 38, 46};

// Every level's error map on the session's scale, one panel each, with one scalar bar.
RenderedImage render_montage(const ViewerSession& session, const MontageOptions& options = {});

// Writes an RGB PNG through OpenImageIO, to a temporary file renamed when complete.
// Throws InputError naming `path` when it cannot be written.
void write_png(const RenderedImage& image, const std::string& path);

// Opens a window and runs until it is closed. Keys: n / PageDown next level, p / PageUp
// previous, w wireframe, b baked appearance, e error colours, r reset the camera, q quit.
void run_viewer_window(const ViewerSession& session, const RenderOptions& options);

// The perceptual colour map of every error map (viridis: dark blue for no error, through green,
// to yellow at the top of the range): the RGB colour in [0, 1] at position t in [0, 1].
std::array<double, 3> error_colour(double t);

}  // namespace meshlod
