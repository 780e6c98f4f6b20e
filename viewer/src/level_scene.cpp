// One level on screen: original | level | error map side by side under one camera, an overlay
// of counts and distances, and the histogram of the level's distances below. The same scene is
// rendered off screen (render_level) and in a window with keys to step and toggle.
#include "vtk_scene.h"

#include <fmt/format.h>

#include <vtkAxis.h>
#include <vtkChartXY.h>
#include <vtkContextActor.h>
#include <vtkContextScene.h>
#include <vtkFloatArray.h>
#include <vtkInteractorStyleTrackballCamera.h>
#include <vtkObjectFactory.h>
#include <vtkPlotBar.h>
#include <vtkRenderWindowInteractor.h>
#include <vtkTable.h>
#include <vtkTextProperty.h>

#include <cstring>
#include <memory>

namespace meshlod {

namespace {

using detail::make;

constexpr std::array<double, 3> panel_background{0.16, 0.16, 0.19};
constexpr std::array<double, 3> histogram_background{1.0, 1.0, 1.0};
constexpr double light_text[3] = {0.95, 0.95, 0.95};
constexpr int scale_ticks = 5;
constexpr int histogram_bins = 48;

class LevelScene {
 public:
  LevelScene(const ViewerSession& session, const RenderOptions& options, vtkRenderWindow* window, bool interactive)
      : session_(session), options_(options), original_actors_(session.original) {
    const int width = options.width, height = options.height;
    const int panels_height = static_cast<int>(height * 0.72);
    // The scalar bar has a strip of its own right of the error map, so it never covers the mesh.
    const int legend_width = std::max(170, width / 10);
    const int panel_width = (width - legend_width) / 3;
    original_panel_ = detail::make_panel(window, width, height, 0, 0, panel_width, panels_height, panel_background);
    level_panel_ =
        detail::make_panel(window, width, height, panel_width, 0, panel_width, panels_height, panel_background);
    error_panel_ =
        detail::make_panel(window, width, height, 2 * panel_width, 0, panel_width, panels_height, panel_background);
    auto legend_panel = detail::make_panel(window, width, height, 3 * panel_width, 0, width - 3 * panel_width,
                                           panels_height, panel_background);
    histogram_panel_ = detail::make_panel(window, width, height, 0, panels_height, width, height - panels_height,
                                          histogram_background);

    camera_ = make<vtkCamera>();
    for (vtkRenderer* r : {original_panel_.Get(), level_panel_.Get(), error_panel_.Get()}) r->SetActiveCamera(camera_);
    detail::frame_view(error_panel_, camera_, options.view, bounding_box(session.original));

    const int font = std::max(11, height / 50);
    lookup_table_ = detail::make_error_lookup_table(session.range_max, session.diagonal, scale_ticks);
    detail::make_legend(legend_panel, lookup_table_, scale_ticks, "distance\nunits | % diag.", light_text, font);

    original_label_ = detail::make_label(light_text, font);
    level_label_ = detail::make_label(light_text, font);
    error_label_ = detail::make_label(light_text, font);
    original_panel_->AddActor2D(original_label_);
    level_panel_->AddActor2D(level_label_);
    error_panel_->AddActor2D(error_label_);
    original_label_->SetInput(
        fmt::format("original  {}\n{}", detail::file_name(session.original_path), detail::mesh_counts(session.original))
            .c_str());
    original_actors_.add_to(original_panel_);
    if (interactive) {
      auto help = detail::make_label(light_text, font - 2);
      help->SetInput(
          "n/p, PageDown/PageUp: level   w: wireframe\nb: baked maps   e: error colours   r: reset   q: quit");
      help->GetTextProperty()->SetVerticalJustificationToBottom();
      help->SetPosition(0.02, 0.02);
      original_panel_->AddActor2D(help);
    }

    make_histogram(font);
    level_actors_.resize(session.levels.size());
    error_actors_.resize(session.levels.size());
    show_level(options.level);
  }

  size_t level() const { return options_.level; }
  vtkRenderer* error_panel() const { return error_panel_; }

  void show_level(size_t k) {
    if (level_actors_[options_.level]) level_actors_[options_.level]->remove_from(level_panel_);
    if (error_actors_[options_.level]) error_panel_->RemoveActor(error_actors_[options_.level]);
    options_.level = k;
    if (!level_actors_[k]) level_actors_[k] = std::make_unique<detail::MeshActors>(session_.levels[k].mesh);
    if (!error_actors_[k]) error_actors_[k] = detail::make_error_actor(session_.levels[k].error, lookup_table_);
    level_actors_[k]->add_to(level_panel_);
    error_panel_->AddActor(error_actors_[k]);
    update_histogram();
    apply_toggles();
  }

  void set_toggles(const DisplayToggles& toggles) {
    options_.toggles = toggles;
    apply_toggles();
  }
  const DisplayToggles& toggles() const { return options_.toggles; }

 private:
  void apply_toggles() {
    const size_t k = options_.level;
    const ViewerLevel& level = session_.levels[k];
    original_actors_.apply(options_.toggles);
    level_actors_[k]->apply(options_.toggles);
    detail::show_error_colours(error_actors_[k], options_.toggles.error_colours);

    std::string level_text = fmt::format("LOD {} of {}  {}\n{}", k + 1, session_.levels.size(),
                                         detail::file_name(level.path), detail::mesh_counts(level.mesh));
    if (options_.toggles.baked_appearance && !level_actors_[k]->has_baked_maps())
      level_text += "\nno baked maps: plain material";
    level_label_->SetInput(level_text.c_str());

    const bool on_level = session_.direction == ErrorDirection::lod;
    const std::string what = on_level ? fmt::format("on LOD {}: distance to the original", k + 1)
                                      : fmt::format("on the original: distance to LOD {}", k + 1);
    const DistanceStats& m = level.measured;
    error_label_->SetInput(fmt::format("error {}\nmax {}\nmean {}\nRMS {}\ncolour range 0 - {}", what,
                                       detail::distance_text(m.max, session_.diagonal),
                                       detail::distance_text(m.mean, session_.diagonal),
                                       detail::distance_text(m.rms, session_.diagonal),
                                       detail::distance_text(session_.range_max, session_.diagonal))
                               .c_str());
  }

  void make_histogram(int font) {
    chart_ = make<vtkChartXY>();
    chart_->GetTitleProperties()->SetFontSize(font);
    vtkAxis* x = chart_->GetAxis(vtkAxis::BOTTOM);
    x->SetTitle("distance (model units)");
    x->SetBehavior(vtkAxis::FIXED);
    x->SetRange(0.0, session_.range_max);
    vtkAxis* y = chart_->GetAxis(vtkAxis::LEFT);
    y->SetTitle("samples");
    for (vtkAxis* axis : {x, y}) {
      axis->GetTitleProperties()->SetFontSize(font);
      axis->GetLabelProperties()->SetFontSize(font - 2);
    }
    auto scene = make<vtkContextScene>();
    scene->AddItem(chart_);
    auto actor = make<vtkContextActor>();
    actor->SetScene(scene);
    histogram_panel_->AddActor(actor);
    scene->SetRenderer(histogram_panel_);
  }

  void update_histogram() {
    const ViewerLevel& level = session_.levels[options_.level];
    const std::vector<size_t> counts = distance_histogram(level.error.distance, session_.range_max, histogram_bins);
    auto centres = make<vtkFloatArray>();
    centres->SetName("distance");
    auto samples = make<vtkFloatArray>();
    samples->SetName("samples");
    for (int i = 0; i < histogram_bins; ++i) {
      centres->InsertNextValue(static_cast<float>(session_.range_max * (i + 0.5) / histogram_bins));
      samples->InsertNextValue(static_cast<float>(counts[i]));
    }
    histogram_table_ = make<vtkTable>();
    histogram_table_->AddColumn(centres);
    histogram_table_->AddColumn(samples);
    chart_->ClearPlots();
    auto* bars = vtkPlotBar::SafeDownCast(chart_->AddPlot(vtkChart::BAR));
    bars->SetInputData(histogram_table_, 0, 1);
    bars->SetLookupTable(lookup_table_);
    bars->ScalarVisibilityOn();
    bars->SelectColorArray("distance");
    chart_->SetTitle(fmt::format("LOD {}: distances of {} samples on the {}", options_.level + 1,
                                 level.error.distance.size(),
                                 session_.direction == ErrorDirection::lod ? "level" : "original"));
  }

  const ViewerSession& session_;
  RenderOptions options_;
  vtkSmartPointer<vtkRenderer> original_panel_, level_panel_, error_panel_, histogram_panel_;
  vtkSmartPointer<vtkCamera> camera_;
  vtkSmartPointer<vtkLookupTable> lookup_table_;
  vtkSmartPointer<vtkTextActor> original_label_, level_label_, error_label_;
  vtkSmartPointer<vtkChartXY> chart_;
  vtkSmartPointer<vtkTable> histogram_table_;
  detail::MeshActors original_actors_;
  std::vector<std::unique_ptr<detail::MeshActors>> level_actors_;  // built when first shown
  std::vector<vtkSmartPointer<vtkActor>> error_actors_;            // built when first shown
};

void check_render_options(const ViewerSession& session, const RenderOptions& options) {
  if (options.level >= session.levels.size())
    throw UsageError("", fmt::format("--level must be from 1 to {}", session.levels.size()));
  if (options.width < 64 || options.height < 64 || options.width > 16384 || options.height > 16384)
    throw UsageError("", "--size must be from 64x64 to 16384x16384");
}

// The trackball camera, with the viewer's keys in place of the default ones they would shadow.
class ViewerInteractorStyle : public vtkInteractorStyleTrackballCamera {
 public:
  static ViewerInteractorStyle* New();
  vtkTypeMacro(ViewerInteractorStyle, vtkInteractorStyleTrackballCamera);
  LevelScene* scene = nullptr;
  size_t level_count = 1;

  void OnKeyPress() override {
    const std::string key = this->Interactor->GetKeySym() ? this->Interactor->GetKeySym() : "";
    DisplayToggles toggles = scene->toggles();
    if (key == "n" || key == "Next") {
      scene->show_level((scene->level() + 1) % level_count);
    } else if (key == "p" || key == "Prior") {
      scene->show_level((scene->level() + level_count - 1) % level_count);
    } else if (key == "w") {
      toggles.wireframe = !toggles.wireframe;
      scene->set_toggles(toggles);
    } else if (key == "b") {
      toggles.baked_appearance = !toggles.baked_appearance;
      scene->set_toggles(toggles);
    } else if (key == "e") {
      toggles.error_colours = !toggles.error_colours;
      scene->set_toggles(toggles);
    } else {
      vtkInteractorStyleTrackballCamera::OnKeyPress();
      return;
    }
    this->Interactor->Render();
  }
  // The default style would also act on these characters (wireframe, exit, pick, surface).
  void OnChar() override {
    const char c = this->Interactor->GetKeyCode();
    if (c != 0 && std::strchr("npwbes", c)) return;
    vtkInteractorStyleTrackballCamera::OnChar();
  }
};
vtkStandardNewMacro(ViewerInteractorStyle);

}  // namespace

RenderedImage render_level(const ViewerSession& session, const RenderOptions& options) {
  check_render_options(session, options);
  auto window = detail::make_offscreen_window(options.width, options.height);
  LevelScene scene(session, options, window, false);
  RenderedImage image = detail::grab_pixels(window);
  image.error_panel = detail::panel_projection(scene.error_panel(), options.width, options.height);
  return image;
}

void run_viewer_window(const ViewerSession& session, const RenderOptions& options) {
  check_render_options(session, options);
  auto window = make<vtkRenderWindow>();
  window->SetSize(options.width, options.height);
  window->SetWindowName("meshlod-view");
  LevelScene scene(session, options, window, true);
  auto interactor = make<vtkRenderWindowInteractor>();
  auto style = make<ViewerInteractorStyle>();
  style->scene = &scene;
  style->level_count = session.levels.size();
  interactor->SetInteractorStyle(style);
  interactor->SetRenderWindow(window);
  window->Render();
  interactor->Initialize();
  interactor->Start();
}

}  // namespace meshlod
