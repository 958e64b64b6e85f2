#include "tools/draw/video.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <filesystem>
#include <optional>
#include <vector>

#include <fmt/format.h>

#include "koop/core/error.hpp"
#include "koop/core/atomic_file.hpp"
#include "tools/draw/picture.hpp"
#include "tools/draw/subprocess.hpp"

namespace fs = std::filesystem;

namespace koop::draw {

namespace {

constexpr const char* kNoFfmpeg =
    "ffmpeg not found: install the Debian package ffmpeg, or write PNG frames with -o DIR/";

bool ends_with_ci(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  return std::equal(suffix.begin(), suffix.end(), s.end() - static_cast<std::ptrdiff_t>(suffix.size()),
                    [](char a, char b) { return std::tolower(static_cast<unsigned char>(a)) == b; });
}

/// Numbered PNG files in a directory that appears when they are all written.
class PngFrames final : public FrameSink {
 public:
  explicit PngFrames(const std::string& dir) : dir_(dir) {}
  void add(cairo_surface_t* frame, int) override {
    write_png(fmt::format("{}/frame_{:05}.png", dir_.temp_path(), count_++), frame);
  }
  void finish() override { dir_.commit(); }

 private:
  AtomicDir dir_;
  int count_ = 0;
};

/// Frames piped raw into ffmpeg, which encodes them into a temporary file renamed onto the target at the end (or
/// straight into a FIFO or device).
class FfmpegVideo final : public FrameSink {
 public:
  /// Starts ffmpeg reading width x height raw frames at `fps` and encoding them with `encoding` (its output
  /// options); throws koop::Error if ffmpeg is not installed.
  FfmpegVideo(const std::string& path, int width, int height, double fps, const std::vector<std::string>& encoding,
              std::string note)
      : path_(path), out_(path), width_(width), height_(height), note_(std::move(note)) {
    std::vector<std::string> argv{"ffmpeg", "-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo",
                                  // cairo's ARGB32 is a native-endian word: B, G, R, A bytes on little-endian
                                  "-pix_fmt", std::endian::native == std::endian::little ? "bgra" : "argb",
                                  "-video_size", fmt::format("{}x{}", width, height),
                                  "-framerate", fmt::format("{:g}", fps), "-i", "pipe:0"};
    if (out_.writes_to_descriptor())  // ffmpeg's own stdout and stderr are its log
      throw Error("cannot write a video to " + path + ", a descriptor of koop's: give a file or a FIFO");
    argv.insert(argv.end(), encoding.begin(), encoding.end());
    argv.push_back(out_.temp_path());
    ffmpeg_ = std::make_unique<ChildProcess>(argv);
    if (!ffmpeg_->started()) throw Error(kNoFfmpeg);
  }

  void add(cairo_surface_t* frame, int copies) override {
    cairo_surface_flush(frame);
    const unsigned char* data = cairo_image_surface_get_data(frame);
    const int stride = cairo_image_surface_get_stride(frame);
    const auto row_bytes = static_cast<std::size_t>(width_) * 4;
    for (int c = 0; c < copies; ++c)
      for (int y = 0; y < height_; ++y)
        if (!ffmpeg_->write(data + static_cast<std::ptrdiff_t>(y) * stride, row_bytes)) fail();
  }

  void finish() override {
    if (ffmpeg_->wait() != 0) fail();
    std::error_code ec;
    if (!out_.writes_through() && (fs::file_size(out_.temp_path(), ec) == 0 || ec))
      throw Error("ffmpeg wrote nothing to " + path_);
    out_.commit();
  }

  std::string note() const override { return note_; }

 private:
  [[noreturn]] void fail() {
    ffmpeg_->wait();
    const std::string why = ffmpeg_->last_output_line();
    throw Error("ffmpeg failed to write " + path_ + (why.empty() ? "" : ": " + why));
  }

  std::string path_;
  AtomicFile out_;  // declared before ffmpeg_, so ffmpeg has exited before its temporary file goes
  std::unique_ptr<ChildProcess> ffmpeg_;
  int width_, height_;
  std::string note_;
};

}  // namespace

VideoFormat video_format(const std::string& path) {
  std::error_code ec;
  if (!path.empty() && (path.back() == '/' || fs::is_directory(path, ec))) return VideoFormat::PngFrames;
  if (ends_with_ci(path, ".gif")) return VideoFormat::Gif;
  if (ends_with_ci(path, ".mp4")) return VideoFormat::Mp4;
  throw Error("output " + path + " must be FILE.gif, FILE.mp4 or DIR/ (PNG frames)");
}

std::unique_ptr<FrameSink> open_frame_sink(const std::string& path, int width, int height, double fps) {
  const VideoFormat format = video_format(path);
  if (format == VideoFormat::PngFrames) return std::make_unique<PngFrames>(path);
  const std::optional<std::string> encoders = program_output({"ffmpeg", "-hide_banner", "-encoders"});
  if (!encoders) throw Error(kNoFfmpeg);
  std::vector<std::string> encoding;
  std::string note;
  if (format == VideoFormat::Gif) {
    // One palette made for the whole clip, then each frame mapped onto it: far better than the default palette.
    encoding = {"-filter_complex", "split[a][b];[a]palettegen=stats_mode=full[p];[b][p]paletteuse=dither=none",
                "-loop", "0", "-f", "gif"};
  } else {
    // yuv420p (what players expect) needs even sizes: pad by a pixel where needed.
    encoding = {"-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p"};
    if (encoders->find(" libx264 ") != std::string::npos) {
      encoding.insert(encoding.end(), {"-c:v", "libx264", "-preset", "medium", "-crf", "23"});
    } else {
      encoding.insert(encoding.end(), {"-c:v", "mpeg4", "-q:v", "3"});
      note = "this ffmpeg has no libx264 encoder, so the MP4 holds MPEG-4 part 2 video (H.264 needs an ffmpeg "
             "built with libx264, as Debian's is)";
    }
    encoding.insert(encoding.end(), {"-movflags", "+faststart", "-f", "mp4"});
  }
  return std::make_unique<FfmpegVideo>(path, width, height, fps, encoding, note);
}

}  // namespace koop::draw
