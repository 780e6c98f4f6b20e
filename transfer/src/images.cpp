// Images in and out of the baker: OpenImageIO for every decode and encode, push-pull gutter
// filling, bilinear lookups with glTF's wrap modes.
#include "images.h"

#include "meshlod/huge_pages.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

namespace meshlod {

namespace {

BakedMap read_with(std::unique_ptr<OIIO::ImageInput> input, const std::string& name) {
  if (!input) throw InputError(name, "cannot decode the image: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = input->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) throw InputError(name, "the image is empty");
  BakedMap image;
  image.name = name;
  image.width = spec.width;
  image.height = spec.height;
  image.channels = std::min(spec.nchannels, 4);
  image.texels.resize(size_t(image.width) * image.height * image.channels);
  if (!input->read_image(0, 0, 0, image.channels, OIIO::TypeDesc::FLOAT, image.texels.data()))
    throw InputError(name, "cannot decode the image: " + input->geterror());
  return image;
}

// Texel index along one axis for an integer coordinate, under a wrap mode.
int wrap_index(int i, int n, WrapMode mode) {
  switch (mode) {
    case WrapMode::clamp_to_edge:
      return std::clamp(i, 0, n - 1);
    case WrapMode::mirrored_repeat: {
      const int period = ((i % (2 * n)) + 2 * n) % (2 * n);
      return period < n ? period : 2 * n - 1 - period;
    }
    default:
      return ((i % n) + n) % n;
  }
}

Vec4f texel(const BakedMap& image, int x, int y) {
  const float* p = &image.texels[(size_t(y) * image.width + x) * image.channels];
  switch (image.channels) {
    case 1:
      return Vec4f(p[0], p[0], p[0], 1);
    case 2:
      return Vec4f(p[0], p[0], p[0], p[1]);
    case 3:
      return Vec4f(p[0], p[1], p[2], 1);
    default:
      return Vec4f(p[0], p[1], p[2], p[3]);
  }
}

}  // namespace

namespace detail {

BakedMap decode_texture(const Texture& texture, const std::string& mesh_name) {
  if (texture.encoded.empty()) return read_with(OIIO::ImageInput::open(texture.path), texture.path);
  // OpenImageIO picks its decoder from the name's extension.
  const std::string extension = texture.mime_type == "image/png" ? "png" : "jpg";
  OIIO::Filesystem::IOMemReader reader(texture.encoded.data(), texture.encoded.size());
  const std::string name = mesh_name + " (embedded texture)";
  return read_with(OIIO::ImageInput::open("embedded." + extension, nullptr, &reader), name);
}

Vec4f sample_bilinear(const BakedMap& image, const Vec2f& uv, WrapMode wrap_s, WrapMode wrap_t) {
  const float x = uv.x() * image.width - 0.5f, y = uv.y() * image.height - 0.5f;
  const float fx = std::floor(x), fy = std::floor(y);
  const float ax = x - fx, ay = y - fy;
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const int xa = wrap_index(x0, image.width, wrap_s), xb = wrap_index(x0 + 1, image.width, wrap_s);
  const int ya = wrap_index(y0, image.height, wrap_t), yb = wrap_index(y0 + 1, image.height, wrap_t);
  return (1 - ay) * ((1 - ax) * texel(image, xa, ya) + ax * texel(image, xb, ya)) +
         ay * ((1 - ax) * texel(image, xa, yb) + ax * texel(image, xb, yb));
}

}  // namespace detail

Vec4f sample_map(const BakedMap& map, const Vec2f& uv) {
  return detail::sample_bilinear(map, uv, WrapMode::clamp_to_edge, WrapMode::clamp_to_edge);
}

BakedMap read_map(const std::string& path) {
  return read_with(OIIO::ImageInput::open(path), path);
}

void fill_gutters(BakedMap& map, const std::vector<uint8_t>& covered) {
  // Level 0 is the map with weights 0/1; each coarser level averages the weighted 2x2 children
  // (push), then every texel short of full weight takes the rest from its parent (pull).
  struct Level {
    int width, height;
    std::vector<float> value;   // channels per texel, already divided by the weight
    std::vector<float> weight;  // in [0, 1]
  };
  const int channels = map.channels;
  std::vector<Level> levels;
  // Level 0 takes the map's texels for the time of the fill (the pull writes them back).
  std::vector<float> weight = huge_page_vector<float>(covered.size());
  std::copy(covered.begin(), covered.end(), weight.begin());
  levels.push_back({map.width, map.height, std::move(map.texels), std::move(weight)});
  while (levels.back().width > 1 || levels.back().height > 1) {
    const Level& fine = levels.back();
    Level coarse{(fine.width + 1) / 2, (fine.height + 1) / 2, {}, {}};
    coarse.value = huge_page_vector(size_t(coarse.width) * coarse.height * channels, 0.0f);
    coarse.weight = huge_page_vector(size_t(coarse.width) * coarse.height, 0.0f);
    tbb::parallel_for(0, coarse.height, [&](int y) {
      for (int x = 0; x < coarse.width; ++x) {
        const size_t c = size_t(y) * coarse.width + x;
        float weight_sum = 0;
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx) {
            const int fx = 2 * x + dx, fy = 2 * y + dy;
            if (fx >= fine.width || fy >= fine.height) continue;
            const size_t f = size_t(fy) * fine.width + fx;
            const float w = fine.weight[f];
            weight_sum += w;
            for (int k = 0; k < channels; ++k) coarse.value[c * channels + k] += w * fine.value[f * channels + k];
          }
        if (weight_sum > 0)
          for (int k = 0; k < channels; ++k) coarse.value[c * channels + k] /= weight_sum;
        coarse.weight[c] = std::min(weight_sum, 1.0f);
      }
    });
    levels.push_back(std::move(coarse));
  }
  for (size_t l = levels.size() - 1; l-- > 0;) {
    Level& fine = levels[l];
    const Level& coarse = levels[l + 1];
    tbb::parallel_for(0, fine.height, [&](int y) {
      for (int x = 0; x < fine.width; ++x) {
        const size_t f = size_t(y) * fine.width + x, c = size_t(y / 2) * coarse.width + x / 2;
        const float w = fine.weight[f];
        if (w >= 1) continue;
        for (int k = 0; k < channels; ++k)
          fine.value[f * channels + k] = w * fine.value[f * channels + k] + (1 - w) * coarse.value[c * channels + k];
        fine.weight[f] = 1;
      }
    });
  }
  map.texels = std::move(levels[0].value);
}

void dilate_charts(std::vector<BakedMap*> maps, TexelCharts& charts, std::vector<uint8_t>& filled, int rings) {
  const int width = charts.width, height = charts.height;
  std::vector<uint8_t> grown = huge_page_vector<uint8_t>(filled.size());
  for (int ring = 0; ring < rings; ++ring) {
    // A texel joins this ring when a neighbour was filled before it: it reads only texels
    // filled in earlier rings, so writing in place changes nothing another texel reads.
    std::copy(filled.begin(), filled.end(), grown.begin());
    tbb::parallel_for(0, height, [&](int y) {
      for (int x = 0; x < width; ++x) {
        const size_t i = size_t(y) * width + x;
        if (filled[i]) continue;
        int count = 0;
        int32_t chart = TexelCharts::mixed_chart;
        bool single_chart = true;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int nx = x + dx, ny = y + dy;
            if (nx < 0 || ny < 0 || nx >= width || ny >= height) continue;
            const size_t n = size_t(ny) * width + nx;
            if (!filled[n]) continue;
            if (count == 0) chart = charts.chart[n];
            single_chart = single_chart && charts.chart[n] == chart;
            ++count;
          }
        if (count == 0) continue;
        for (BakedMap* map : maps) {
          const int c = map->channels;
          float* out = &map->texels[i * c];
          std::fill(out, out + c, 0.0f);
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const int nx = x + dx, ny = y + dy;
              if (nx < 0 || ny < 0 || nx >= width || ny >= height || !filled[size_t(ny) * width + nx]) continue;
              const float* in = &map->texels[(size_t(ny) * width + nx) * c];
              for (int k = 0; k < c; ++k) out[k] += in[k] / count;
            }
        }
        charts.chart[i] = single_chart ? chart : TexelCharts::mixed_chart;
        grown[i] = 1;
      }
    });
    filled.swap(grown);
  }
}

void write_map(const BakedMap& map, const std::string& path, ImageBits bits) {
  const std::filesystem::path target(path);
  const std::string temporary =
      (target.parent_path() / fmt::format("{}.tmp{}{}", target.stem().string(), getpid(), target.extension().string()))
          .string();
  auto output = OIIO::ImageOutput::create(temporary);
  if (!output) throw InputError(path, "no image writer for this extension: " + OIIO::geterror());
  const OIIO::TypeDesc format = bits == ImageBits::uint8    ? OIIO::TypeDesc::UINT8
                                : bits == ImageBits::uint16 ? OIIO::TypeDesc::UINT16
                                                            : OIIO::TypeDesc::HALF;
  OIIO::ImageSpec spec(map.width, map.height, map.channels, format);
  // Dithering spreads the 8-bit rounding error as noise instead of bands; its pattern depends
  // only on the texel position, so the output stays the same on every run.
  if (bits == ImageBits::uint8) spec.attribute("oiio:dither", 1);
  // zlib level 3: a 2048^2 normal map is written ~1.8 s sooner than at the default 6, 6% larger.
  spec.attribute("png:compressionLevel", 3);
  const bool written =
      output->open(temporary, spec) && output->write_image(OIIO::TypeDesc::FLOAT, map.texels.data()) && output->close();
  if (!written) {
    const std::string problem = output->geterror();
    std::remove(temporary.c_str());
    throw InputError(path, "cannot write the image: " + problem);
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    std::remove(temporary.c_str());
    throw InputError(path, "cannot rename the finished image into place");
  }
}

}  // namespace meshlod
