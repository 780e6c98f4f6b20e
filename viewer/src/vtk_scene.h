// Internal: the VTK pieces render_level, render_montage and the window are built from.
#pragma once

#include "meshlod/viewer.h"

#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkLookupTable.h>
#include <vtkPolyData.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkSmartPointer.h>
#include <vtkTextActor.h>
#include <vtkTexture.h>

#include <string>
#include <vector>

namespace meshlod::detail {

template <class T>
vtkSmartPointer<T> make() {
  return vtkSmartPointer<T>::New();
}

// A mesh as VTK actors, one per material (each material has its own textures), shaded either
// plainly (grey, Phong) or with its baked maps through VTK's PBR. Textures are decoded the first
// time the baked appearance is asked for.
class MeshActors {
 public:
  explicit MeshActors(const Mesh& mesh);
  void add_to(vtkRenderer* renderer) const;
  void remove_from(vtkRenderer* renderer) const;
  void apply(const DisplayToggles& toggles);
  // Whether the mesh has UVs and any material a base colour or normal texture.
  bool has_baked_maps() const;

 private:
  struct Part {
    vtkSmartPointer<vtkActor> actor;
    uint32_t material = 0;
    vtkSmartPointer<vtkPolyData> surface;             // the plain look's input
    vtkSmartPointer<vtkPolyData> with_tangents;       // a normal map's input; null without one
    vtkSmartPointer<vtkTexture> base_colour, normal;  // null when absent or unreadable
  };
  void load_textures();

  const Mesh& mesh_;
  std::vector<Part> parts_;
  bool textures_loaded_ = false;
};

// The error map colours: viridis over [0, range_max], with % of the diagonal as annotations at
// the scalar bar's ticks.
vtkSmartPointer<vtkLookupTable> make_error_lookup_table(double range_max, double diagonal, int ticks);

// A level's error map as an unlit actor: the colours on screen are exactly the scalar bar's.
vtkSmartPointer<vtkActor> make_error_actor(const ErrorMap& map, vtkLookupTable* lookup_table);
// With error colours off, the same surface plain and lit.
void show_error_colours(vtkActor* actor, bool on);

// A vertical scalar bar: ticks in model units on the right, % of the diagonal on the left (outside
// the actor's box: leave room there). Untitled; the caller labels it (see make_legend).
vtkSmartPointer<vtkScalarBarActor> make_scalar_bar(vtkLookupTable* lookup_table, int ticks, const double text_rgb[3],
                                                   int font_pixels);

// The scalar bar with its title above, filling `legend` (a renderer of its own).
void make_legend(vtkRenderer* legend, vtkLookupTable* lookup_table, int ticks, const std::string& title,
                 const double text_rgb[3], int font_pixels);

vtkSmartPointer<vtkTextActor> make_label(const double text_rgb[3], int font_pixels);

// Points `camera` at the box from the named side; the renderer then frames the box.
void frame_view(vtkRenderer* renderer, vtkCamera* camera, ViewDirection view, const BoundingBox& box);

// A renderer covering the pixel rectangle (x, y from the top left, w x h) of a width x height window.
vtkSmartPointer<vtkRenderer> make_panel(vtkRenderWindow* window, int width, int height, int x, int y, int w, int h,
                                        const std::array<double, 3>& background);

// Where the renderer's viewport lies, and how its camera projects.
PanelProjection panel_projection(vtkRenderer* renderer, int window_width, int window_height);

vtkSmartPointer<vtkRenderWindow> make_offscreen_window(int width, int height);
// Renders and reads back the window's pixels.
RenderedImage grab_pixels(vtkRenderWindow* window);

std::string file_name(const std::string& path);
// "N triangles, V vertices".
std::string mesh_counts(const Mesh& mesh);
// "0.00123 (0.045%)": a distance and its share of the diagonal.
std::string distance_text(double distance, double diagonal);

}  // namespace meshlod::detail
