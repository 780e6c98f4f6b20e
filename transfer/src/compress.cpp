// Block compression through NVIDIA Texture Tools 2 (it writes the DDS container too), decoding
// through OpenImageIO's DDS reader, and the errors between chains.
#include "meshlod/compress.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <fmt/format.h>
#include <nvtt/nvtt.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace meshlod {

namespace {

// Collects what NVTT writes (the DDS header, then each level's blocks) in memory.
class ByteSink : public nvtt::OutputHandler, public nvtt::ErrorHandler {
 public:
  void beginImage(int, int, int, int, int, int) override {}
  bool writeData(const void* data, int size) override {
    const auto* bytes = static_cast<const uint8_t*>(data);
    bytes_.insert(bytes_.end(), bytes, bytes + size);
    return true;
  }
  void error(nvtt::Error e) override { error_ = nvtt::errorString(e); }

  std::vector<uint8_t> bytes_;
  std::string error_;
};

uint8_t to_byte(float v) {
  return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f));
}

// NVTT's input: B, G, R, A bytes per texel. Grey maps are spread to RGB, alpha is 1 without one.
std::vector<uint8_t> bgra8(const BakedMap& level) {
  const size_t texels = size_t(level.width) * level.height;
  std::vector<uint8_t> out(texels * 4);
  for (size_t i = 0; i < texels; ++i) {
    const float* p = &level.texels[i * level.channels];
    const float r = p[0], g = level.channels >= 3 ? p[1] : p[0], b = level.channels >= 3 ? p[2] : p[0];
    const float a = level.channels == 4 ? p[3] : level.channels == 2 ? p[1] : 1.0f;
    out[i * 4 + 0] = to_byte(b);
    out[i * 4 + 1] = to_byte(g);
    out[i * 4 + 2] = to_byte(r);
    out[i * 4 + 3] = to_byte(a);
  }
  return out;
}

float angle_degrees(const Vec3f& a, const Vec3f& b) {
  return static_cast<float>(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0f, 1.0f)) * 180.0 / M_PI);
}

Vec3f decoded_normal(const BakedMap& level, size_t i) {
  const float* p = &level.texels[i * level.channels];
  return 2 * Vec3f(p[0], p[1], p[2]).array() - 1;
}

// A copy of `level` in which, in every 4x4 block (a compression block) holding covered texels,
// each gutter texel's channels are clamped to the range of the block's covered texels: the
// block's endpoints then span only what the surface needs. The gutter keeps its values
// elsewhere.
BakedMap clamp_gutters_to_blocks(const BakedMap& level, const std::vector<uint8_t>& covered) {
  if (covered.size() != size_t(level.width) * level.height || level.channels > 4)
    throw std::invalid_argument("coverage of another size than its mip level, or more than 4 channels");
  BakedMap clamped = level;
  const int c = level.channels;
  for (int by = 0; by < level.height; by += 4)
    for (int bx = 0; bx < level.width; bx += 4) {
      std::array<float, 4> low, high;
      low.fill(std::numeric_limits<float>::infinity());
      high.fill(-std::numeric_limits<float>::infinity());
      bool any_covered = false, any_gutter = false;
      for (int y = by; y < std::min(by + 4, level.height); ++y)
        for (int x = bx; x < std::min(bx + 4, level.width); ++x) {
          const size_t i = size_t(y) * level.width + x;
          if (!covered[i]) {
            any_gutter = true;
            continue;
          }
          any_covered = true;
          for (int k = 0; k < c; ++k)
            low[k] = std::min(low[k], level.texels[i * c + k]), high[k] = std::max(high[k], level.texels[i * c + k]);
        }
      if (!any_covered || !any_gutter) continue;
      for (int y = by; y < std::min(by + 4, level.height); ++y)
        for (int x = bx; x < std::min(bx + 4, level.width); ++x) {
          const size_t i = size_t(y) * level.width + x;
          if (covered[i]) continue;
          for (int k = 0; k < c; ++k) clamped.texels[i * c + k] = std::clamp(level.texels[i * c + k], low[k], high[k]);
        }
    }
  return clamped;
}

}  // namespace

const char* block_format_name(BlockFormat format) {
  switch (format) {
    case BlockFormat::bc1:
      return "BC1";
    case BlockFormat::bc3:
      return "BC3";
    default:
      return "BC5";
  }
}

BlockFormat choose_block_format(const BakedMap& base, MapEncoding encoding) {
  if (encoding == MapEncoding::normal_vector) return BlockFormat::bc5;
  if (base.channels == 4)
    for (size_t i = 3; i < base.texels.size(); i += 4)
      if (base.texels[i] < 254.0f / 255.0f) return BlockFormat::bc3;
  return BlockFormat::bc1;
}

CompressedTexture compress_mip_chain(const std::vector<BakedMap>& chain, BlockFormat format,
                                     const std::vector<std::vector<uint8_t>>& coverage) {
  if (chain.empty()) throw std::runtime_error("no mip level to compress");
  nvtt::InputOptions input;
  input.setTextureLayout(nvtt::TextureType_2D, chain[0].width, chain[0].height);
  // Equal gammas: NVTT converts nothing; the levels given are used as they are.
  input.setGamma(1.0f, 1.0f);
  input.setMipmapGeneration(true, static_cast<int>(chain.size()) - 1);
  CompressedTexture result;
  result.format = format;
  for (size_t level = 0; level < chain.size(); ++level) {
    const std::vector<uint8_t> texels =
        bgra8(level < coverage.size() ? clamp_gutters_to_blocks(chain[level], coverage[level]) : chain[level]);
    if (!input.setMipmapData(texels.data(), chain[level].width, chain[level].height, 1, 0, static_cast<int>(level)))
      throw std::runtime_error(
          fmt::format("NVTT refused mip level {} ({}x{})", level, chain[level].width, chain[level].height));
    result.rgba8_bytes += texels.size();
  }
  nvtt::CompressionOptions compression;
  compression.setFormat(format == BlockFormat::bc1   ? nvtt::Format_BC1
                        : format == BlockFormat::bc3 ? nvtt::Format_BC3
                                                     : nvtt::Format_BC5);
  // NVTT 2.0.8's BC1 modes above the fastest give different blocks from run to run (they
  // depend on memory addresses: the same bytes come out with address randomization off), so
  // BC1 uses the fastest, which is reproducible; BC3 and BC5 are reproducible at production.
  compression.setQuality(format == BlockFormat::bc1 ? nvtt::Quality_Fastest : nvtt::Quality_Production);
  ByteSink sink;
  nvtt::OutputOptions output;
  output.setOutputHandler(&sink);
  output.setErrorHandler(&sink);
  output.setOutputHeader(true);
  if (!nvtt::Compressor().process(input, compression, output))
    throw std::runtime_error("NVTT could not compress the texture: " + sink.error_);
  result.dds = std::move(sink.bytes_);
  return result;
}

std::vector<BakedMap> decode_dds(const std::vector<uint8_t>& dds, const std::string& name) {
  OIIO::Filesystem::IOMemReader reader(const_cast<uint8_t*>(dds.data()), dds.size());
  // OpenImageIO picks its decoder from the name's extension.
  auto input = OIIO::ImageInput::open("texture.dds", nullptr, &reader);
  if (!input) throw InputError(name, "cannot decode the DDS image: " + OIIO::geterror());
  std::vector<BakedMap> levels;
  for (int mip = 0; input->seek_subimage(0, mip); ++mip) {
    const OIIO::ImageSpec& spec = input->spec();
    const int channels = std::min(spec.nchannels, 4);
    std::vector<float> stored(size_t(spec.width) * spec.height * channels);
    if (!input->read_image(0, mip, 0, channels, OIIO::TypeDesc::FLOAT, stored.data()))
      throw InputError(name, fmt::format("cannot decode DDS level {}: {}", mip, input->geterror()));
    BakedMap level{name, spec.width, spec.height, channels, std::move(stored)};
    if (channels == 2) {  // BC5: X and Y; Z rebuilt as a shader does
      BakedMap normal{name, level.width, level.height, 3, std::vector<float>(size_t(level.width) * level.height * 3)};
      for (size_t i = 0; i < size_t(level.width) * level.height; ++i) {
        const float x = 2 * level.texels[i * 2] - 1, y = 2 * level.texels[i * 2 + 1] - 1;
        const float z = std::sqrt(std::max(0.0f, 1 - x * x - y * y));
        normal.texels[i * 3 + 0] = level.texels[i * 2];
        normal.texels[i * 3 + 1] = level.texels[i * 2 + 1];
        normal.texels[i * 3 + 2] = 0.5f * z + 0.5f;
      }
      level = std::move(normal);
    }
    levels.push_back(std::move(level));
  }
  if (levels.empty()) throw InputError(name, "the DDS image has no levels");
  return levels;
}

std::vector<LevelError> compare_chains(const std::vector<BakedMap>& reference, const std::vector<BakedMap>& decoded,
                                       MapEncoding encoding, const std::vector<std::vector<uint8_t>>& coverage) {
  std::vector<LevelError> errors;
  const size_t levels = std::min({reference.size(), decoded.size(), coverage.size()});
  for (size_t l = 0; l < levels; ++l) {
    const BakedMap &a = reference[l], &b = decoded[l];
    if (a.width != b.width || a.height != b.height)
      throw std::runtime_error(
          fmt::format("mip level {} is {}x{} against {}x{}", l, b.width, b.height, a.width, a.height));
    LevelError e;
    e.width = a.width;
    e.height = a.height;
    std::vector<float> angles;
    double squared_error = 0;
    for (size_t i = 0; i < size_t(a.width) * a.height; ++i) {
      if (!coverage[l][i]) continue;
      ++e.texels;
      if (encoding == MapEncoding::normal_vector) {
        angles.push_back(angle_degrees(decoded_normal(a, i), decoded_normal(b, i)));
        continue;
      }
      for (int k = 0; k < std::min({3, a.channels, b.channels}); ++k) {
        const double d = double(to_byte(a.texels[i * a.channels + k])) - to_byte(b.texels[i * b.channels + k]);
        squared_error += d * d;
      }
    }
    if (encoding == MapEncoding::normal_vector && !angles.empty()) {
      double sum = 0;
      for (float angle : angles) sum += angle;
      e.mean_angle_degrees = sum / angles.size();
      const size_t rank = std::min(angles.size() - 1, size_t(std::ceil(0.99 * angles.size())) - 1);
      std::nth_element(angles.begin(), angles.begin() + rank, angles.end());
      e.p99_angle_degrees = angles[rank];
    }
    if (encoding != MapEncoding::normal_vector) {
      const double mse = e.texels ? squared_error / (3.0 * e.texels) : 0.0;
      e.psnr_db = mse > 0 ? 10 * std::log10(255.0 * 255.0 / mse) : std::numeric_limits<double>::infinity();
    }
    errors.push_back(e);
  }
  return errors;
}

EngineTexture make_engine_texture(const BakedMap& map, const TexelCharts& charts) {
  const MapEncoding encoding = encoding_of(map);
  const std::vector<BakedMap> chain = build_mip_chain(map, encoding);
  EngineTexture texture;
  texture.name = map.name;
  const std::vector<std::vector<uint8_t>> coverage = coverage_chain(charts);
  texture.compressed = compress_mip_chain(chain, choose_block_format(map, encoding), coverage);
  texture.errors = compare_chains(chain, decode_dds(texture.compressed.dds, map.name + ".dds"), encoding, coverage);
  return texture;
}

}  // namespace meshlod
