#pragma once
// Where rendered frames go: numbered PNG files in a directory, or a GIF or MP4 encoded by ffmpeg (a program run
// as a child process, frames piped in raw). Each output appears whole or not at all.

#include <cairo.h>

#include <memory>
#include <string>

namespace koop::draw {

/// The outputs a frame sink can write.
enum class VideoFormat { PngFrames, Gif, Mp4 };

/// The format `path` asks for: DIR/ (or an existing directory) for PNG frames, FILE.gif or FILE.mp4; throws
/// koop::Error for anything else.
VideoFormat video_format(const std::string& path);

/// Receives frames in order and completes the output at the end.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  /// Appends `copies` copies of `frame`, an ARGB32 image surface of the sink's size (copies hold a frame longer
  /// in a video; PNG frames write it once).
  virtual void add(cairo_surface_t* frame, int copies = 1) = 0;
  /// Completes the output and moves it into place; throws koop::Error if the encoder failed.
  virtual void finish() = 0;
  /// What the user should know about how the output was made (e.g. the encoder chosen); may be empty.
  virtual std::string note() const { return ""; }
};

/// Opens `path` for width x height frames shown at `fps`. Everything that can be checked before drawing is
/// checked here (ffmpeg installed, the path writable), throwing koop::Error with one line that says what to do.
std::unique_ptr<FrameSink> open_frame_sink(const std::string& path, int width, int height, double fps);

}  // namespace koop::draw
