#include "libavd/media/video_reader.h"

extern "C" {
#include <libavutil/display.h>
#include <libavutil/imgutils.h>
}

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "libavd/core/error.h"
#include "libavd/media/ffmpeg_util.h"

namespace avd::media {
namespace {
constexpr const char* kComponent = "media.reader";
using internal::AvErrorText;
using internal::DescribeStreams;
using internal::FormatPtr;
using internal::FramePtr;
using internal::LastLog;
using internal::MakeFrame;
using internal::MakePacket;
using internal::OpenDecoder;
using internal::OpenedStream;
using internal::OpenInput;
using internal::PacketPtr;
using internal::ReadPacket;
using internal::SwsPtr;
using internal::TicksToSeconds;

int StreamRotation(const AVStream* st) {
  const uint8_t* matrix = av_stream_get_side_data(st, AV_PKT_DATA_DISPLAYMATRIX, nullptr);
  if (!matrix) return 0;
  const double deg = av_display_rotation_get(reinterpret_cast<const int32_t*>(matrix));
  if (std::isnan(deg)) return 0;
  int r = static_cast<int>(std::lround(deg)) % 360;
  if (r > 180) r -= 360;
  if (r <= -180) r += 360;
  return r;
}

// Nearest tick of `t_s` in `tb`.
int64_t SecondsToTicks(double t_s, AVRational tb) {
  const long double ticks = static_cast<long double>(t_s) * tb.den / tb.num;
  return static_cast<int64_t>(std::llround(ticks));
}

bool Planar420(AVPixelFormat f) { return f == AV_PIX_FMT_YUV420P || f == AV_PIX_FMT_YUVJ420P; }

// Y, U and V planes at an output size and the three merged (ScaleThenConvert), with the 2x2-box
// steps on the way down: kept from frame to frame, so that only the first allocates.
struct ScaledPlanes {
  cv::Mat y, u, v, merged;
  cv::Mat half_a, half_b;
  void Fit(cv::Size size) {
    if (y.size() == size) return;
    y.create(size, CV_8UC1);
    u.create(size, CV_8UC1);
    v.create(size, CV_8UC1);
  }
};

// Y'CbCr (8 bit, limited or full range; BT.709 or BT.601) to B'G'R' or R'G'B' as one 3x4 matrix
// over (Y, Cb, Cr, 1): R = Y + 2(1-Kr) Cr, B = Y + 2(1-Kb) Cb, G = (Y - Kr R - Kb B) / Kg.
cv::Matx34f YccToColour(bool bt709, bool full_range, bool rgb) {
  const double kr = bt709 ? 0.2126 : 0.299;
  const double kb = bt709 ? 0.0722 : 0.114;
  const double kg = 1.0 - kr - kb;
  const double ys = full_range ? 1.0 : 255.0 / 219.0;
  const double cs = full_range ? 1.0 : 255.0 / 224.0;
  const double y0 = full_range ? 0.0 : 16.0;
  const double r_cr = cs * 2 * (1 - kr);
  const double b_cb = cs * 2 * (1 - kb);
  const double g_cb = -b_cb * kb / kg;
  const double g_cr = -r_cr * kr / kg;
  // Rows: (Y, Cb, Cr) weights and the offset that centres the chroma and lifts the black level.
  const double r[4] = {ys, 0, r_cr, -ys * y0 - 128 * r_cr};
  const double g[4] = {ys, g_cb, g_cr, -ys * y0 - 128 * (g_cb + g_cr)};
  const double b[4] = {ys, b_cb, 0, -ys * y0 - 128 * b_cb};
  const double* rows[3] = {rgb ? r : b, g, rgb ? b : r};
  cv::Matx34f m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) m(i, j) = static_cast<float>(rows[i][j]);
  return m;
}

// 8-bit formats whose first plane is the luma (Y) plane.
bool LumaFirst(AVPixelFormat f) {
  switch (f) {
    case AV_PIX_FMT_YUV420P:
    case AV_PIX_FMT_YUVJ420P:
    case AV_PIX_FMT_YUV422P:
    case AV_PIX_FMT_YUVJ422P:
    case AV_PIX_FMT_YUV444P:
    case AV_PIX_FMT_YUVJ444P:
    case AV_PIX_FMT_NV12:
    case AV_PIX_FMT_NV21:
    case AV_PIX_FMT_GRAY8:
      return true;
    default:
      return false;
  }
}

// Whether the luma already spans [0, 255]: the J formats, GRAY8, or a frame flagged full range.
bool FullRange(const AVFrame* f) {
  switch (f->format) {
    case AV_PIX_FMT_YUVJ420P:
    case AV_PIX_FMT_YUVJ422P:
    case AV_PIX_FMT_YUVJ444P:
    case AV_PIX_FMT_GRAY8:
      return true;
    default:
      return f->color_range == AVCOL_RANGE_JPEG;
  }
}

// Y in [16, 235] to [0, 255], as swscale does for gray output.
const cv::Mat& LimitedToFullRange() {
  static const cv::Mat lut = [] {
    cv::Mat m(1, 256, CV_8U);
    for (int i = 0; i < 256; ++i) {
      m.at<uint8_t>(i) = cv::saturate_cast<uint8_t>(std::lround((i - 16) * 255.0 / 219.0));
    }
    return m;
  }();
  return lut;
}

int64_t FrameTimestampOf(const AVFrame* f) {
  return f->best_effort_timestamp != AV_NOPTS_VALUE ? f->best_effort_timestamp : f->pts;
}
}  // namespace

cv::Size FitWithin(int width, int height, int max_side_px) {
  const int big = std::max(width, height);
  if (max_side_px <= 0 || big <= max_side_px) return {width, height};
  const double k = static_cast<double>(max_side_px) / big;
  return {std::max(2, static_cast<int>(width * k) & ~1),
          std::max(2, static_cast<int>(height * k) & ~1)};
}

void VideoReaderOptions::Check() const {
  CheckOption(width >= 0 && height >= 0, kComponent, "output width and height must be >= 0");
  CheckOption(crop.width >= 0 && crop.height >= 0 && crop.x >= 0 && crop.y >= 0, kComponent,
              "crop must have a non-negative origin and size");
  CheckOption(threads >= 0, kComponent, "threads must be >= 0 (0 = automatic)");
}

struct VideoReader::Impl {
  std::string path;
  VideoReaderOptions options;
  FormatPtr fmt;
  OpenedStream vs;
  FramePtr frame = MakeFrame();
  PacketPtr packet = MakePacket();
  SwsPtr sws;
  VideoStreamInfo info;
  bool flushing = false;  // the decoder was sent the end of stream
  bool done = false;
  int64_t next_index = 0;  // -1: unknown (after a seek), found from the timestamp table
  int64_t seek_target = std::numeric_limits<int64_t>::min();
  bool check_overshoot = false;
  int64_t backoff_ticks = 0;
  std::shared_ptr<const std::vector<FrameTimestamp>> table;  // null until first needed
  int64_t last_ts = AV_NOPTS_VALUE;  // of the last decoded frame, for frames without any time
  int64_t last_delta = 0;
  DecodeDamage damage;
  ScaledPlanes planes;  // options.scale_in_yuv
  cv::Mat into;         // Read(frame, into): the caller's buffer for this frame

  // Next decoded frame into `frame`; false at the end.
  bool DecodeNext() {
    while (true) {
      int ret = avcodec_receive_frame(vs.codec.get(), frame.get());
      if (ret == 0) {
        NoteFrameDamage();
        return true;
      }
      if (ret == AVERROR_EOF) return false;
      if (ret != AVERROR(EAGAIN)) {
        throw Error(kComponent,
                    StrCat(path, ": decoding failed: ", AvErrorText(ret), " ", LastLog()));
      }
      if (flushing) return false;
      if (!ReadPacket(fmt.get(), packet.get(), path, kComponent)) {
        flushing = true;
        avcodec_send_packet(vs.codec.get(), nullptr);
        continue;
      }
      if (packet->stream_index != vs.index) {
        av_packet_unref(packet.get());
        continue;
      }
      ret = avcodec_send_packet(vs.codec.get(), packet.get());
      const int64_t pkt_pos = packet->pos;
      av_packet_unref(packet.get());
      if (ret < 0 && ret != AVERROR(EAGAIN)) {
        // Refused (a damaged packet): skipped and counted, the next keyframe or slice recovers.
        if (ret == AVERROR(ENOMEM))
          throw Error(kComponent, StrCat(path, ": out of memory while decoding"));
        ++damage.refused_packets;
        if (damage.first.empty()) {
          damage.first = StrCat("video packet at byte ", pkt_pos, " refused: ", AvErrorText(ret),
                                " ", LastLog());
        }
      }
    }
  }

  void NoteFrameDamage() {
    const AVFrame* f = frame.get();
    if (f->decode_error_flags == 0 && !(f->flags & AV_FRAME_FLAG_CORRUPT)) return;
    ++damage.damaged_frames;
    if (damage.first.empty()) {
      const int64_t ts = FrameTimestampOf(f);
      char flags[16];
      std::snprintf(flags, sizeof(flags), "0x%x", static_cast<unsigned>(f->decode_error_flags));
      damage.first = StrCat("frame at ",
                            ts == AV_NOPTS_VALUE ? std::string("unknown time")
                                                 : StrCat(info.time_base.seconds(ts), " s"),
                            " decoded with errors concealed (flags ", flags,
                            f->flags & AV_FRAME_FLAG_CORRUPT ? ", corrupt" : "", ")");
    }
  }

  void SeekTicks(int64_t seek_ts) {
    int ret = avformat_seek_file(fmt.get(), vs.index, std::numeric_limits<int64_t>::min(), seek_ts,
                                 seek_ts, 0);
    if (ret < 0) ret = av_seek_frame(fmt.get(), vs.index, seek_ts, AVSEEK_FLAG_BACKWARD);
    if (ret < 0) {
      throw Error(kComponent, StrCat(path, ": cannot seek to ", info.time_base.seconds(seek_ts),
                                     " s: ", AvErrorText(ret)));
    }
    avcodec_flush_buffers(vs.codec.get());
    flushing = false;
    done = false;
    last_ts = AV_NOPTS_VALUE;
  }

  // Back to the very first packet: by byte position, which every demuxer that seeks at all
  // supports, then by timestamp.
  void SeekToStart() {
    int ret = av_seek_frame(fmt.get(), vs.index, StreamStartTicks(), AVSEEK_FLAG_BACKWARD);
    if (ret < 0)
      ret = avformat_seek_file(fmt.get(), -1, std::numeric_limits<int64_t>::min(), 0, 0, 0);
    if (ret < 0)
      throw Error(kComponent, StrCat(path, ": cannot seek to the start: ", AvErrorText(ret)));
    avcodec_flush_buffers(vs.codec.get());
    flushing = false;
    done = false;
    last_ts = AV_NOPTS_VALUE;
  }

  void ApplyDecoderOptions() {
    vs.codec->skip_loop_filter = options.skip_loop_filter ? AVDISCARD_ALL : AVDISCARD_DEFAULT;
  }

  int64_t StreamStartTicks() const {
    return vs.stream->start_time != AV_NOPTS_VALUE ? vs.stream->start_time : 0;
  }

  void Convert(AVFrame* f, VideoFrame* out) {
    ApplyCrop(f);
    const cv::Size size = OutputSize(f);
    const auto src_fmt = static_cast<AVPixelFormat>(f->format);
    const bool gray = options.pixel_format == PixelFormat::kGray;
    const bool down = size.width < f->width || size.height < f->height;
    if (gray && LumaFirst(src_fmt)) {
      out->image = Rotate(GrayFromLuma(f, size));
    } else if (!gray && down && options.scale_in_yuv && Planar420(src_fmt)) {
      out->image = Rotate(ScaleThenConvert(f, size));
    } else {
      out->image = Rotate(Swscale(f, size));
    }
    if (into.empty() || out->image.data == into.data) return;
    if (out->image.size() != into.size() || out->image.type() != into.type()) {
      throw Error(kComponent, StrCat(path, ": frame ", out->index, " is ", out->image.cols, "x",
                                     out->image.rows, ", not the ", into.cols, "x", into.rows,
                                     " of the buffer it was to be read into"));
    }
    out->image.copyTo(into);
    out->image = into;
  }

  void ApplyCrop(AVFrame* f) const {
    if (options.crop.empty()) return;
    const cv::Rect whole(0, 0, f->width, f->height);
    const cv::Rect c = options.crop & whole;
    if (c != options.crop) {
      throw Error(kComponent, StrCat(path, ": crop ", options.crop.width, "x", options.crop.height,
                                     "+", options.crop.x, "+", options.crop.y, " lies outside the ",
                                     f->width, "x", f->height, " frame"));
    }
    f->crop_left = static_cast<size_t>(c.x);
    f->crop_top = static_cast<size_t>(c.y);
    f->crop_right = static_cast<size_t>(f->width - c.x - c.width);
    f->crop_bottom = static_cast<size_t>(f->height - c.y - c.height);
    const int ret = av_frame_apply_cropping(f, AV_FRAME_CROP_UNALIGNED);
    if (ret < 0) throw Error(kComponent, StrCat(path, ": cannot crop: ", AvErrorText(ret)));
  }

  cv::Size OutputSize(const AVFrame* f) const {
    int out_w = options.width;
    int out_h = options.height;
    if (out_w == 0 && out_h == 0) {
      out_w = f->width;
      out_h = f->height;
    } else if (out_w == 0) {
      out_w = std::max(
          1, static_cast<int>(std::lround(static_cast<double>(f->width) * out_h / f->height)));
    } else if (out_h == 0) {
      out_h = std::max(
          1, static_cast<int>(std::lround(static_cast<double>(f->height) * out_w / f->width)));
    }
    return {out_w, out_h};
  }

  // Gray is the luma plane: expand limited range with a table, resize with OpenCV. Several
  // times cheaper than swscale's generic gray path.
  cv::Mat GrayFromLuma(const AVFrame* f, cv::Size size) {
    const cv::Mat luma(f->height, f->width, CV_8UC1, f->data[0],
                       static_cast<size_t>(f->linesize[0]));
    // Resize first (the decoder's plane is only read), then map the range on the smaller image.
    cv::Mat image(size, CV_8UC1);
    if (size.width != f->width || size.height != f->height) {
      cv::resize(
          luma, image, size, 0, 0,
          (size.width < f->width || size.height < f->height) ? cv::INTER_AREA : cv::INTER_LINEAR);
      if (!FullRange(f)) cv::LUT(image, LimitedToFullRange(), image);
    } else if (FullRange(f)) {
      luma.copyTo(image);
    } else {
      cv::LUT(luma, LimitedToFullRange(), image);
    }
    return image;
  }

  AVPixelFormat OutputFormat() const {
    switch (options.pixel_format) {
      case PixelFormat::kGray:
        return AV_PIX_FMT_GRAY8;
      case PixelFormat::kRgb:
        return AV_PIX_FMT_RGB24;
      case PixelFormat::kBgr:
        break;
    }
    return AV_PIX_FMT_BGR24;
  }

  // The stream's own matrix and range (iPhone: BT.709, limited range) on a conversion to RGB.
  static void UseStreamColours(SwsContext* ctx, const AVFrame* f) {
    const int* coeffs =
        sws_getCoefficients(f->colorspace == AVCOL_SPC_BT709 ? SWS_CS_ITU709 : SWS_CS_DEFAULT);
    const int src_full = f->color_range == AVCOL_RANGE_JPEG ? 1 : 0;
    sws_setColorspaceDetails(ctx, coeffs, src_full, sws_getCoefficients(SWS_CS_DEFAULT), 1, 0,
                             1 << 16, 1 << 16);
  }

  void CheckScaler(const SwsContext* ctx, const AVFrame* f) const {
    if (ctx) return;
    throw Error(kComponent, StrCat(path, ": cannot convert pixel format ",
                                   av_get_pix_fmt_name(static_cast<AVPixelFormat>(f->format))));
  }

  // Room for a `size` image that swscale writes: its SIMD converters may write up to 64 bytes
  // past the last row's end, so spare rows come with it. rowRange() of a continuous Mat stays
  // continuous.
  cv::Mat NewSwsImage(cv::Size size, int type) {
    const int row_bytes = size.width * CV_ELEM_SIZE(type);
    const int spare_rows = 1 + 64 / std::max(row_bytes, 1);
    return cv::Mat(size.height + spare_rows, size.width, type).rowRange(0, size.height);
  }

  static void ScaleInto(SwsContext* ctx, const AVFrame* f, const cv::Mat& image) {
    uint8_t* dst[4] = {image.data, nullptr, nullptr, nullptr};
    const int dst_stride[4] = {static_cast<int>(image.step[0]), 0, 0, 0};
    sws_scale(ctx, f->data, f->linesize, 0, f->height, dst, dst_stride);
  }

  cv::Mat Swscale(const AVFrame* f, cv::Size size) {
    const int flags = (size.width < f->width || size.height < f->height) ? SWS_AREA : SWS_BILINEAR;
    const AVPixelFormat dst_fmt = OutputFormat();
    sws.reset(sws_getCachedContext(sws.release(), f->width, f->height,
                                   static_cast<AVPixelFormat>(f->format), size.width, size.height,
                                   dst_fmt, flags, nullptr, nullptr, nullptr));
    CheckScaler(sws.get(), f);
    UseStreamColours(sws.get(), f);
    cv::Mat image = NewSwsImage(size, dst_fmt == AV_PIX_FMT_GRAY8 ? CV_8UC1 : CV_8UC3);
    ScaleInto(sws.get(), f, image);
    return image;
  }

  // options.scale_in_yuv: the 4:2:0 planes scaled to Y, U and V planes at the output size, then
  // converted by one 3x4 matrix (the stream's, as UseStreamColours). Each plane is halved by an
  // exact 2x2 box while it stays at least twice the output, then taken the rest of the way
  // (less than 2x) bilinearly: within half a level of swscale's area pixels down to a third of
  // the source, blurrier further down (ScaleInYuvStaysNearTheReference), at a fifth of its
  // SWS_AREA cost on 720p -> 480x270 (0.08 vs 0.42 ms a frame for the three planes here: its
  // area filter runs generic code at 2.67x; the bilinear path is OpenCV's SIMD).
  cv::Mat ScaleThenConvert(const AVFrame* f, cv::Size size) {
    planes.Fit(size);
    const int cw = AV_CEIL_RSHIFT(f->width, 1), ch = AV_CEIL_RSHIFT(f->height, 1);
    ScalePlane(cv::Mat(f->height, f->width, CV_8UC1, f->data[0], f->linesize[0]), &planes.y);
    ScalePlane(cv::Mat(ch, cw, CV_8UC1, f->data[1], f->linesize[1]), &planes.u);
    ScalePlane(cv::Mat(ch, cw, CV_8UC1, f->data[2], f->linesize[2]), &planes.v);
    const cv::Mat ycc[3] = {planes.y, planes.u, planes.v};
    cv::merge(ycc, 3, planes.merged);
    // Straight into the caller's buffer where it fits and nothing turns the frame afterwards.
    const bool direct = !into.empty() && into.size() == size && into.type() == CV_8UC3 &&
                        (!options.apply_rotation || info.rotation_deg == 0);
    cv::Mat image = direct ? into : cv::Mat(size, CV_8UC3);
    cv::transform(planes.merged, image,
                  YccToColour(f->colorspace == AVCOL_SPC_BT709, f->color_range == AVCOL_RANGE_JPEG,
                              options.pixel_format == PixelFormat::kRgb));
    return image;
  }

  // `src` into `dst` (its size and buffer kept): 2x2 boxes while that stays at least dst's size,
  // then bilinear (or a copy).
  void ScalePlane(const cv::Mat& src, cv::Mat* dst) {
    cv::Mat cur = src;
    cv::Mat* halves[2] = {&planes.half_a, &planes.half_b};
    for (int k = 0; cur.cols / 2 >= dst->cols && cur.rows / 2 >= dst->rows; k ^= 1) {
      cv::resize(cur, *halves[k], cv::Size(cur.cols / 2, cur.rows / 2), 0, 0, cv::INTER_AREA);
      cur = *halves[k];
    }
    if (cur.size() == dst->size()) {
      cur.copyTo(*dst);
    } else {
      cv::resize(cur, *dst, dst->size(), 0, 0, cv::INTER_LINEAR);
    }
  }

  cv::Mat Rotate(const cv::Mat& image) const {
    if (!options.apply_rotation || info.rotation_deg == 0) return image;
    // av_display_rotation_get() is counter-clockwise; -90 means "turn clockwise to view".
    const int theta = -info.rotation_deg;
    cv::Mat rotated;
    if (theta == 90 || theta == -270)
      cv::rotate(image, rotated, cv::ROTATE_90_CLOCKWISE);
    else if (theta == -90 || theta == 270)
      cv::rotate(image, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    else if (theta == 180 || theta == -180)
      cv::rotate(image, rotated, cv::ROTATE_180);
    else
      rotated = image;
    return rotated;
  }
};

VideoReader::VideoReader(const std::string& path, const VideoReaderOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  impl_->path = path;
  impl_->options = options;
  impl_->fmt = OpenInput(path, kComponent);
  impl_->vs = OpenDecoder(impl_->fmt.get(), AVMEDIA_TYPE_VIDEO, path, kComponent, options.threads);
  // Only the video stream is demuxed: skipping the others costs nothing and saves their reads.
  for (unsigned i = 0; i < impl_->fmt->nb_streams; ++i) {
    if (static_cast<int>(i) != impl_->vs.index) impl_->fmt->streams[i]->discard = AVDISCARD_ALL;
  }
  VideoStreamInfo& info = impl_->info;
  const AVStream* st = impl_->vs.stream;
  info.stream_index = impl_->vs.index;
  info.codec = avcodec_get_name(st->codecpar->codec_id);
  info.width = st->codecpar->width;
  info.height = st->codecpar->height;
  info.rotation_deg = StreamRotation(st);
  info.time_base = TimeBase{st->time_base.num, st->time_base.den};
  info.nominal_fps = st->avg_frame_rate.den ? av_q2d(st->avg_frame_rate) : 0.0;
  info.start_s = TicksToSeconds(impl_->StreamStartTicks(), st->time_base);
  impl_->ApplyDecoderOptions();
}

VideoReader::~VideoReader() = default;

void VideoReader::SetOutput(const VideoReaderOptions& options) {
  options.Check();
  const int threads = impl_->options.threads;
  impl_->options = options;
  impl_->options.threads = threads;
  impl_->ApplyDecoderOptions();
}

const VideoStreamInfo& VideoReader::info() const { return impl_->info; }
const std::string& VideoReader::path() const { return impl_->path; }

bool VideoReader::Read(VideoFrame* out, const cv::Mat& into) {
  impl_->into = into;
  try {
    const bool got = Read(out);
    impl_->into = cv::Mat();
    return got;
  } catch (...) {
    impl_->into = cv::Mat();
    throw;
  }
}

bool VideoReader::Read(VideoFrame* out) {
  Impl& d = *impl_;
  if (d.done) return false;
  while (true) {
    if (!d.DecodeNext()) {
      d.done = true;
      return false;
    }
    if (d.frame->flags & AV_FRAME_FLAG_DISCARD) {
      av_frame_unref(d.frame.get());
      continue;
    }
    int64_t ts = FrameTimestampOf(d.frame.get());
    bool estimated = false;
    if (ts == AV_NOPTS_VALUE) {
      if (d.last_ts == AV_NOPTS_VALUE || d.last_delta <= 0) {
        throw Error(kComponent, StrCat(d.path, ": a decoded frame has no timestamp (the container ",
                                       "gives none and FFmpeg cannot guess one)"));
      }
      ts = d.last_ts + d.last_delta;
      estimated = true;
    }
    if (d.last_ts != AV_NOPTS_VALUE && ts > d.last_ts) d.last_delta = ts - d.last_ts;
    d.last_ts = ts;
    if (d.check_overshoot) {
      d.check_overshoot = false;
      // The keyframe FFmpeg chose lies after the target: seek further back and try again.
      if (ts > d.seek_target && ts > d.StreamStartTicks()) {
        const AVRational tb = d.vs.stream->time_base;
        d.backoff_ticks = d.backoff_ticks == 0 ? SecondsToTicks(1.0, tb) : d.backoff_ticks * 2;
        const int64_t seek_ts = d.seek_target - d.backoff_ticks;
        av_frame_unref(d.frame.get());
        if (seek_ts <= d.StreamStartTicks()) {
          d.SeekToStart();
        } else {
          d.SeekTicks(seek_ts);
          d.check_overshoot = true;
        }
        continue;
      }
    }
    if (ts < d.seek_target) {
      av_frame_unref(d.frame.get());
      continue;
    }
    out->pts = ts;
    out->pts_s = TicksToSeconds(ts, d.vs.stream->time_base);
    out->key = d.frame->key_frame != 0;
    out->pts_estimated = estimated;
    if (d.next_index < 0) {
      const auto& table = Timestamps();
      const auto it =
          std::lower_bound(table.begin(), table.end(), ts,
                           [](const FrameTimestamp& a, int64_t v) { return a.pts < v; });
      d.next_index = it - table.begin();
    }
    out->index = d.next_index++;
    d.Convert(d.frame.get(), out);
    av_frame_unref(d.frame.get());
    return true;
  }
}

void VideoReader::Seek(double t_s) {
  Impl& d = *impl_;
  const AVRational tb = d.vs.stream->time_base;
  d.seek_target = SecondsToTicks(t_s, tb);
  d.backoff_ticks = 0;
  d.next_index = -1;
  if (d.seek_target <= d.StreamStartTicks()) {
    d.SeekToStart();
    d.check_overshoot = false;
  } else {
    d.SeekTicks(d.seek_target);
    d.check_overshoot = true;
  }
}

void VideoReader::SkipTo(double t_s) {
  Impl& d = *impl_;
  const int64_t target = SecondsToTicks(t_s, d.vs.stream->time_base);
  if (d.last_ts == AV_NOPTS_VALUE || target <= d.last_ts || d.done) {
    Seek(t_s);
    return;
  }
  d.seek_target = target;
  d.check_overshoot = false;
  d.next_index = -1;  // found again from the timestamp table at the next frame kept
}

bool VideoReader::ReadAt(double t_s, VideoFrame* frame) {
  Seek(t_s);
  return Read(frame);
}

bool VideoReader::ReadIndex(int64_t index, VideoFrame* frame) {
  const auto& table = Timestamps();
  if (index < 0 || index >= static_cast<int64_t>(table.size())) return false;
  Seek(table[static_cast<size_t>(index)].pts_s);
  return Read(frame);
}

const DecodeDamage& VideoReader::damage() const { return impl_->damage; }

const std::vector<FrameTimestamp>& VideoReader::Timestamps() {
  if (!impl_->table)
    impl_->table =
        std::make_shared<const std::vector<FrameTimestamp>>(ScanVideoTimestamps(impl_->path));
  return *impl_->table;
}

void VideoReader::UseTimestamps(std::shared_ptr<const std::vector<FrameTimestamp>> table) {
  impl_->table = std::move(table);
}

double ContainerVideoDurationS(const std::string& path) {
  FormatPtr fmt = OpenInput(path, kComponent);
  const int idx = av_find_best_stream(fmt.get(), AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
  if (idx < 0) return 0;
  const AVStream* st = fmt->streams[idx];
  if (st->duration > 0) return static_cast<double>(st->duration) * av_q2d(st->time_base);
  return fmt->duration > 0 ? static_cast<double>(fmt->duration) / AV_TIME_BASE : 0;
}

std::vector<FrameTimestamp> ScanVideoTimestamps(const std::string& path) {
  FormatPtr fmt = OpenInput(path, kComponent);
  const int idx = av_find_best_stream(fmt.get(), AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
  if (idx < 0) {
    throw Error(kComponent,
                StrCat(path, ": no video stream (the file has: ", DescribeStreams(fmt.get()), ")"));
  }
  for (unsigned i = 0; i < fmt->nb_streams; ++i) {
    if (static_cast<int>(i) != idx) fmt->streams[i]->discard = AVDISCARD_ALL;
  }
  const AVRational tb = fmt->streams[idx]->time_base;
  std::vector<FrameTimestamp> out;
  bool missing_pts = false;
  PacketPtr pkt = MakePacket();
  while (ReadPacket(fmt.get(), pkt.get(), path, kComponent)) {
    if (pkt->stream_index == idx && !(pkt->flags & AV_PKT_FLAG_DISCARD)) {
      if (pkt->pts == AV_NOPTS_VALUE) missing_pts = true;
      out.push_back(
          {pkt->pts, TicksToSeconds(pkt->pts, tb), (pkt->flags & AV_PKT_FLAG_KEY) != 0, false});
    }
    av_packet_unref(pkt.get());
  }
  if (missing_pts) {
    // No per-packet PTS (AVI and raw streams): decode and take FFmpeg's best-effort timestamps.
    out.clear();
    fmt.reset();
    VideoReaderOptions opt;
    opt.width = 16;
    opt.height = 16;
    opt.pixel_format = PixelFormat::kGray;
    VideoReader reader(path, opt);
    VideoFrame f;
    while (reader.Read(&f)) out.push_back({f.pts, f.pts_s, f.key, f.pts_estimated});
    return out;
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const FrameTimestamp& a, const FrameTimestamp& b) { return a.pts < b.pts; });
  return out;
}

}  // namespace avd::media
