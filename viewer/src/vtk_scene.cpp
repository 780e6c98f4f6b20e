#include "vtk_scene.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <fmt/format.h>

#include <vtkCellArray.h>
#include <vtkFloatArray.h>
#include <vtkImageData.h>
#include <vtkMatrix4x4.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkPolyDataNormals.h>
#include <vtkPolyDataTangents.h>
#include <vtkProperty.h>
#include <vtkTextProperty.h>
#include <vtkTexture.h>
#include <vtkUnsignedCharArray.h>
#include <vtkVariant.h>
#include <vtkWindowToImageFilter.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>

namespace meshlod::detail {

namespace {

constexpr double plain_grey[3] = {0.78, 0.78, 0.76};

// The triangles of one material as VTK polygons over the mesh's wedges (VTK's points), with
// the wedges' normals (computed when the mesh has none) and first UV set.
vtkSmartPointer<vtkPolyData> material_polydata(const Mesh& mesh, uint32_t material) {
  auto points = make<vtkPoints>();
  points->SetDataTypeToFloat();
  points->SetNumberOfPoints(static_cast<vtkIdType>(mesh.wedge_count()));
  for (size_t w = 0; w < mesh.wedge_count(); ++w) {
    const Vec3f& p = mesh.positions[mesh.wedge_position[w]];
    points->SetPoint(static_cast<vtkIdType>(w), p.x(), p.y(), p.z());
  }
  auto polys = make<vtkCellArray>();
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint32_t m = mesh.triangle_material.empty() ? 0 : mesh.triangle_material[t];
    if (m != material) continue;
    const vtkIdType ids[3] = {mesh.triangles[t][0], mesh.triangles[t][1], mesh.triangles[t][2]};
    polys->InsertNextCell(3, ids);
  }
  auto data = make<vtkPolyData>();
  data->SetPoints(points);
  data->SetPolys(polys);
  if (mesh.has_uvs(0)) {
    auto uv = make<vtkFloatArray>();
    uv->SetName("uv");
    uv->SetNumberOfComponents(2);
    uv->SetNumberOfTuples(static_cast<vtkIdType>(mesh.wedge_count()));
    // No flip: rows go to VTK in the order OpenImageIO reads them (top first), so glTF's v (0 at
    // the top) is VTK's t as it is.
    for (size_t w = 0; w < mesh.wedge_count(); ++w)
      uv->SetTuple2(static_cast<vtkIdType>(w), mesh.uvs[0][w].x(), mesh.uvs[0][w].y());
    data->GetPointData()->SetTCoords(uv);
  }
  if (mesh.has_normals()) {
    auto normals = make<vtkFloatArray>();
    normals->SetName("normal");
    normals->SetNumberOfComponents(3);
    normals->SetNumberOfTuples(static_cast<vtkIdType>(mesh.wedge_count()));
    for (size_t w = 0; w < mesh.wedge_count(); ++w)
      normals->SetTuple3(static_cast<vtkIdType>(w), mesh.normals[w].x(), mesh.normals[w].y(), mesh.normals[w].z());
    data->GetPointData()->SetNormals(normals);
    return data;
  }
  auto compute = make<vtkPolyDataNormals>();
  compute->SetInputData(data);
  compute->SplittingOff();
  compute->ConsistencyOff();
  compute->AutoOrientNormalsOff();
  compute->Update();
  return compute->GetOutput();
}

// Decodes a texture with OpenImageIO into 8-bit VTK image data; nullptr when it cannot be read
// (loading already checked every texture, so this is only a fallback to the plain look).
vtkSmartPointer<vtkTexture> decode_texture(const Texture& texture, bool srgb) {
  if (texture.empty()) return nullptr;
  OIIO::Filesystem::IOMemReader memory(texture.encoded.data(), texture.encoded.size());
  std::unique_ptr<OIIO::ImageInput> input =
      texture.encoded.empty()
          ? OIIO::ImageInput::open(texture.path)
          : OIIO::ImageInput::open(texture.mime_type == "image/png" ? "embedded.png" : "embedded.jpg", nullptr,
                                   &memory);
  if (!input) return nullptr;
  const OIIO::ImageSpec& spec = input->spec();
  const int channels = std::min(spec.nchannels, 4);
  auto image = make<vtkImageData>();
  image->SetDimensions(spec.width, spec.height, 1);
  image->AllocateScalars(VTK_UNSIGNED_CHAR, channels);
  if (!input->read_image(0, 0, 0, channels, OIIO::TypeDesc::UINT8, image->GetScalarPointer())) return nullptr;
  auto result = make<vtkTexture>();
  result->SetInputData(image);
  result->InterpolateOn();
  result->MipmapOn();
  result->RepeatOn();
  result->SetUseSRGBColorSpace(srgb);
  return result;
}

}  // namespace

MeshActors::MeshActors(const Mesh& mesh) : mesh_(mesh) {
  std::vector<char> used(std::max<size_t>(mesh.materials.size(), 1), 0);
  if (mesh.triangle_material.empty())
    used[0] = 1;
  else
    for (uint32_t m : mesh.triangle_material) used[m] = 1;
  for (uint32_t m = 0; m < used.size(); ++m) {
    if (!used[m]) continue;
    Part part;
    part.material = m;
    part.surface = material_polydata(mesh, m);
    auto mapper = make<vtkPolyDataMapper>();
    mapper->SetInputData(part.surface);
    mapper->ScalarVisibilityOff();
    part.actor = make<vtkActor>();
    part.actor->SetMapper(mapper);
    parts_.push_back(part);
  }
}

void MeshActors::add_to(vtkRenderer* renderer) const {
  for (const Part& p : parts_) renderer->AddActor(p.actor);
}

void MeshActors::remove_from(vtkRenderer* renderer) const {
  for (const Part& p : parts_) renderer->RemoveActor(p.actor);
}

bool MeshActors::has_baked_maps() const {
  if (!mesh_.has_uvs(0)) return false;  // textures without UVs have nowhere to go
  for (const Material& m : mesh_.materials)
    if (!m.base_color_texture.empty() || !m.normal_texture.empty()) return true;
  return false;
}

void MeshActors::load_textures() {
  textures_loaded_ = true;
  if (!mesh_.has_uvs(0)) return;
  for (Part& part : parts_) {
    if (part.material >= mesh_.materials.size()) continue;
    const Material& material = mesh_.materials[part.material];
    part.base_colour = decode_texture(material.base_color_texture, true);
    part.normal = decode_texture(material.normal_texture, false);
    // A normal map needs tangents, which VTK derives from the UVs and normals.
    if (part.normal) {
      auto tangents = make<vtkPolyDataTangents>();
      tangents->SetInputData(part.surface);
      tangents->Update();
      part.with_tangents = tangents->GetOutput();
    }
  }
}

void MeshActors::apply(const DisplayToggles& toggles) {
  if (toggles.baked_appearance && !textures_loaded_) load_textures();
  for (Part& part : parts_) {
    vtkProperty* property = part.actor->GetProperty();
    if (toggles.baked_appearance) {
      const Material* material = part.material < mesh_.materials.size() ? &mesh_.materials[part.material] : nullptr;
      property->SetInterpolationToPBR();
      property->SetMetallic(0.0);
      property->SetRoughness(0.6);
      if (material) {
        const Vec4f& c = material->base_color_factor;
        property->SetColor(c.x(), c.y(), c.z());
      } else {
        property->SetColor(plain_grey[0], plain_grey[1], plain_grey[2]);
      }
    } else {
      property->SetInterpolationToPhong();
      property->SetColor(plain_grey[0], plain_grey[1], plain_grey[2]);
      property->SetSpecular(0.15);
    }
    // PBR reads its textures from the property; the plain look has none.
    property->RemoveAllTextures();
    const bool normal_map = toggles.baked_appearance && part.normal;
    if (toggles.baked_appearance && part.base_colour) property->SetBaseColorTexture(part.base_colour);
    if (normal_map) property->SetNormalTexture(part.normal);
    vtkPolyDataMapper::SafeDownCast(part.actor->GetMapper())
        ->SetInputData(normal_map ? part.with_tangents : part.surface);
    if (toggles.wireframe) {
      property->SetRepresentationToWireframe();
      property->SetLineWidth(1.0f);
    } else {
      property->SetRepresentationToSurface();
    }
  }
}

vtkSmartPointer<vtkLookupTable> make_error_lookup_table(double range_max, double diagonal, int ticks) {
  auto table = make<vtkLookupTable>();
  constexpr int entries = 256;
  table->SetNumberOfTableValues(entries);
  table->SetTableRange(0.0, range_max);
  for (int i = 0; i < entries; ++i) {
    const std::array<double, 3> c = error_colour(double(i) / (entries - 1));
    table->SetTableValue(i, c[0], c[1], c[2], 1.0);
  }
  for (int i = 0; i < ticks; ++i) {
    const double value = range_max * i / (ticks - 1);
    table->SetAnnotation(vtkVariant(value), fmt::format("{:.3g}%", diagonal > 0 ? 100.0 * value / diagonal : 0.0));
  }
  return table;
}

vtkSmartPointer<vtkActor> make_error_actor(const ErrorMap& map, vtkLookupTable* lookup_table) {
  const ResampledSurface& surface = *map.surface;
  auto points = make<vtkPoints>();
  points->SetDataTypeToFloat();
  points->SetNumberOfPoints(static_cast<vtkIdType>(surface.points.size()));
  std::memcpy(points->GetVoidPointer(0), surface.points.data(), surface.points.size() * sizeof(Vec3f));
  auto polys = make<vtkCellArray>();
  polys->AllocateExact(static_cast<vtkIdType>(surface.triangles.size()),
                       static_cast<vtkIdType>(3 * surface.triangles.size()));
  for (const Triangle& t : surface.triangles) {
    const vtkIdType ids[3] = {t[0], t[1], t[2]};
    polys->InsertNextCell(3, ids);
  }
  auto distance = make<vtkFloatArray>();
  distance->SetName("distance");
  distance->SetNumberOfTuples(static_cast<vtkIdType>(map.distance.size()));
  std::copy(map.distance.begin(), map.distance.end(), distance->GetPointer(0));
  auto data = make<vtkPolyData>();
  data->SetPoints(points);
  data->SetPolys(polys);
  data->GetPointData()->SetScalars(distance);

  auto mapper = make<vtkPolyDataMapper>();
  mapper->SetInputData(data);
  mapper->SetLookupTable(lookup_table);
  mapper->UseLookupTableScalarRangeOn();
  mapper->SetScalarModeToUsePointData();
  // Interpolating the scalars (not the colours) across each small triangle keeps every pixel
  // on the colour map.
  mapper->InterpolateScalarsBeforeMappingOn();
  auto actor = make<vtkActor>();
  actor->SetMapper(mapper);
  show_error_colours(actor, true);
  return actor;
}

void show_error_colours(vtkActor* actor, bool on) {
  actor->GetMapper()->SetScalarVisibility(on);
  vtkProperty* property = actor->GetProperty();
  property->SetLighting(!on);
  property->SetColor(plain_grey[0], plain_grey[1], plain_grey[2]);
  property->SetInterpolationToGouraud();
}

vtkSmartPointer<vtkScalarBarActor> make_scalar_bar(vtkLookupTable* lookup_table, int ticks, const double text_rgb[3],
                                                   int font_pixels) {
  auto bar = make<vtkScalarBarActor>();
  bar->SetLookupTable(lookup_table);
  bar->SetNumberOfLabels(ticks);
  bar->SetLabelFormat("%-#6.3g");
  bar->DrawAnnotationsOn();
  bar->SetDrawTickLabels(true);
  bar->SetUnconstrainedFontSize(true);
  bar->SetMaximumNumberOfColors(256);
  for (vtkTextProperty* text : {bar->GetLabelTextProperty(), bar->GetAnnotationTextProperty()}) {
    text->SetColor(text_rgb[0], text_rgb[1], text_rgb[2]);
    text->SetFontSize(font_pixels);
    text->ShadowOff();
    text->BoldOff();
    text->ItalicOff();
  }
  return bar;
}

void make_legend(vtkRenderer* legend, vtkLookupTable* lookup_table, int ticks, const std::string& title,
                 const double text_rgb[3], int font_pixels) {
  auto label = make_label(text_rgb, font_pixels);
  label->SetInput(title.c_str());
  legend->AddActor2D(label);
  auto bar = make_scalar_bar(lookup_table, ticks, text_rgb, font_pixels);
  // The box starts mid-strip: the % labels are drawn left of it.
  bar->SetPosition(0.45, 0.04);
  bar->SetPosition2(0.53, 0.76);
  bar->SetBarRatio(0.25);
  legend->AddActor2D(bar);
}

vtkSmartPointer<vtkTextActor> make_label(const double text_rgb[3], int font_pixels) {
  auto label = make<vtkTextActor>();
  vtkTextProperty* text = label->GetTextProperty();
  text->SetColor(text_rgb[0], text_rgb[1], text_rgb[2]);
  text->SetFontSize(font_pixels);
  text->SetVerticalJustificationToTop();
  text->SetLineSpacing(1.15);
  label->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  label->SetPosition(0.02, 0.97);
  return label;
}

void frame_view(vtkRenderer* renderer, vtkCamera* camera, ViewDirection view, const BoundingBox& box) {
  // Where the camera sits, seen from the box's centre, and which way is up.
  Vec3f from{0, 0, 1}, up{0, 1, 0};
  switch (view) {
    case ViewDirection::front:
      break;
    case ViewDirection::back:
      from = {0, 0, -1};
      break;
    case ViewDirection::left:
      from = {-1, 0, 0};
      break;
    case ViewDirection::right:
      from = {1, 0, 0};
      break;
    case ViewDirection::top:
      from = {0, 1, 0}, up = {0, 0, -1};
      break;
    case ViewDirection::bottom:
      from = {0, -1, 0}, up = {0, 0, 1};
      break;
    case ViewDirection::iso:
      from = Vec3f(1, 1, 1).normalized();
      break;
  }
  const Vec3f centre = 0.5f * (box.min + box.max);
  const Vec3f position = centre + from * std::max(box.diagonal(), 1e-20f);
  camera->SetFocalPoint(centre.x(), centre.y(), centre.z());
  camera->SetPosition(position.x(), position.y(), position.z());
  camera->SetViewUp(up.x(), up.y(), up.z());
  const double bounds[6] = {box.min.x(), box.max.x(), box.min.y(), box.max.y(), box.min.z(), box.max.z()};
  renderer->ResetCamera(bounds);
}

vtkSmartPointer<vtkRenderer> make_panel(vtkRenderWindow* window, int width, int height, int x, int y, int w, int h,
                                        const std::array<double, 3>& background) {
  auto renderer = make<vtkRenderer>();
  // VTK's viewports are fractions with y up; exact pixel edges keep the panels' borders crisp.
  renderer->SetViewport(double(x) / width, double(height - y - h) / height, double(x + w) / width,
                        double(height - y) / height);
  renderer->SetBackground(background[0], background[1], background[2]);
  window->AddRenderer(renderer);
  return renderer;
}

PanelProjection panel_projection(vtkRenderer* renderer, int window_width, int window_height) {
  PanelProjection projection;
  const double* vp = renderer->GetViewport();
  projection.x = static_cast<int>(vp[0] * window_width + 0.5);
  projection.width = static_cast<int>(vp[2] * window_width + 0.5) - projection.x;
  const int bottom = static_cast<int>(vp[1] * window_height + 0.5);
  projection.height = static_cast<int>(vp[3] * window_height + 0.5) - bottom;
  projection.y = window_height - bottom - projection.height;
  vtkMatrix4x4* m = renderer->GetActiveCamera()->GetCompositeProjectionTransformMatrix(
      double(projection.width) / std::max(projection.height, 1), -1, 1);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) projection.world_to_ndc[4 * r + c] = m->GetElement(r, c);
  return projection;
}

vtkSmartPointer<vtkRenderWindow> make_offscreen_window(int width, int height) {
  auto window = make<vtkRenderWindow>();
  window->SetOffScreenRendering(1);
  window->SetSize(width, height);
  // No multisampling: edges are not blended with the background, so every pixel of an error
  // map is a colour of the map.
  window->SetMultiSamples(0);
  return window;
}

RenderedImage grab_pixels(vtkRenderWindow* window) {
  window->Render();
  auto grab = make<vtkWindowToImageFilter>();
  grab->SetInput(window);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  grab->Update();
  vtkImageData* image = grab->GetOutput();
  int dims[3];
  image->GetDimensions(dims);
  RenderedImage result;
  result.width = dims[0];
  result.height = dims[1];
  result.rgb.resize(size_t(dims[0]) * dims[1] * 3);
  const auto* pixels = static_cast<const uint8_t*>(image->GetScalarPointer());
  const size_t row_bytes = size_t(dims[0]) * 3;
  // VTK's first row is the bottom one.
  for (int row = 0; row < dims[1]; ++row)
    std::memcpy(result.rgb.data() + row * row_bytes, pixels + size_t(dims[1] - 1 - row) * row_bytes, row_bytes);
  return result;
}

std::string file_name(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

std::string mesh_counts(const Mesh& mesh) {
  return fmt::format("{} triangles, {} vertices", mesh.triangles.size(), mesh.positions.size());
}

std::string distance_text(double distance, double diagonal) {
  return fmt::format("{:.4g} ({:.3g}%)", distance, diagonal > 0 ? 100.0 * distance / diagonal : 0.0);
}

}  // namespace meshlod::detail
