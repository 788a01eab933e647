#include "libavd/media/clip_writer.h"

extern "C" {
#include <libavutil/channel_layout.h>
#include <libavutil/opt.h>
}

#include <cmath>
#include <numeric>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"
#include "libavd/media/ffmpeg_util.h"

namespace avd::media {
namespace {
constexpr const char* kComponent = "media.writer";
using internal::AvErrorText;
using internal::ClearLastLog;
using internal::CodecPtr;
using internal::FramePtr;
using internal::InstallLogCapture;
using internal::LastLog;
using internal::MakeFrame;
using internal::MakePacket;
using internal::PacketPtr;
using internal::SwsPtr;

const char* EncoderName(AudioCodec c) {
  switch (c) {
    case AudioCodec::kAac:
      return "aac";
    case AudioCodec::kPcm16:
      return "pcm_s16le";
    case AudioCodec::kPcm24:
      return "pcm_s24le";
    case AudioCodec::kPcmFloat:
      return "pcm_f32le";
    case AudioCodec::kNone:
      break;
  }
  return nullptr;
}
}  // namespace

void ClipWriterOptions::Check() const {
  CheckOption(width >= 0 && height >= 0, kComponent, "width and height must be >= 0");
  CheckOption(width == 0 || (width % 2 == 0 && height % 2 == 0 && height > 0), kComponent,
              "H.264 4:2:0 needs an even, non-zero width and height");
  CheckOption(video_time_base.num > 0 && video_time_base.den > 0, kComponent,
              "video_time_base must be positive");
  CheckOption(nominal_fps > 0.0, kComponent, "nominal_fps must be > 0");
  CheckOption(crf >= 0 && crf <= 51, kComponent, "crf must lie in [0, 51]");
  CheckOption(max_b_frames >= -1 && max_b_frames <= 16, kComponent,
              "max_b_frames must lie in [-1, 16]");
  CheckOption(gop_size >= 0, kComponent, "gop_size must be >= 0");
  CheckOption(threads >= 0, kComponent, "threads must be >= 0");
  CheckOption(width > 0 || audio_codec != AudioCodec::kNone, kComponent,
              "nothing to write: no video (width 0) and no audio (codec none)");
  if (audio_codec != AudioCodec::kNone) {
    CheckOption(sample_rate_hz > 0 && sample_rate_hz <= 384000, kComponent,
                "sample_rate_hz must lie in (0, 384000]");
    CheckOption(channels >= 1 && channels <= 8, kComponent, "channels must lie in [1, 8]");
    CheckOption(audio_t0_s >= 0.0, kComponent,
                "audio_t0_s must be >= 0 (a MOV track cannot start before the movie)");
    CheckOption(audio_codec != AudioCodec::kAac || audio_t0_s == 0.0, kComponent,
                "AAC audio must start at 0 (audio_t0_s): the MOV muxer cannot both delay the "
                "track and trim the encoder priming; delay the sound inside the track instead");
  }
}

struct ClipWriter::Impl {
  std::filesystem::path final_path;
  std::unique_ptr<AtomicFile> file;
  ClipWriterOptions options;
  AVFormatContext* fmt = nullptr;
  CodecPtr venc;
  CodecPtr aenc;
  AVStream* vst = nullptr;
  AVStream* ast = nullptr;
  SwsPtr sws;
  FramePtr vframe = MakeFrame();
  FramePtr aframe = MakeFrame();
  PacketPtr packet = MakePacket();
  int64_t last_pts = std::numeric_limits<int64_t>::min();
  int64_t frames_written = 0;
  std::vector<float> pending;  // interleaved audio not yet encoded, from pending_pos on
  size_t pending_pos = 0;
  int64_t audio_next_pts = 0;  // in samples
  int audio_frame_size = 1024;
  bool finished = false;

  ~Impl() {
    if (fmt) {
      if (fmt->pb) avio_closep(&fmt->pb);
      avformat_free_context(fmt);
    }
  }

  // The constructor's steps, from `options`.
  void OpenVideo();
  void OpenAudio();
  void WriteHeader(int track_timescale_lcm);

  [[noreturn]] void Fail(const std::string& what, int ret) const {
    throw Error(kComponent, StrCat(final_path.string(), ": ", what, ": ", AvErrorText(ret),
                                   LastLog().empty() ? "" : " (" + LastLog() + ")"));
  }

  void Drain(AVCodecContext* enc, AVStream* st) {
    while (true) {
      int ret = avcodec_receive_packet(enc, packet.get());
      if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF) return;
      if (ret < 0) Fail("encoding failed", ret);
      av_packet_rescale_ts(packet.get(), enc->time_base, st->time_base);
      packet->stream_index = st->index;
      ret = av_interleaved_write_frame(fmt, packet.get());
      if (ret < 0) Fail("writing a packet failed", ret);
    }
  }

  void EncodeAudioFrame(int n) {
    AVFrame* f = aframe.get();
    av_frame_unref(f);
    f->nb_samples = n;
    f->format = aenc->sample_fmt;
    f->sample_rate = aenc->sample_rate;
    av_channel_layout_copy(&f->ch_layout, &aenc->ch_layout);
    int ret = av_frame_get_buffer(f, 0);
    if (ret < 0) Fail("cannot allocate an audio frame", ret);
    const int ch = options.channels;
    const bool planar = av_sample_fmt_is_planar(aenc->sample_fmt);
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < ch; ++c) {
        float v = pending[pending_pos + static_cast<size_t>(i) * ch + c];
        v = std::max(-1.0f, std::min(1.0f, v));
        const int k = planar ? i : i * ch + c;
        uint8_t* plane = planar ? f->extended_data[c] : f->extended_data[0];
        switch (aenc->sample_fmt) {
          case AV_SAMPLE_FMT_FLTP:
          case AV_SAMPLE_FMT_FLT:
            reinterpret_cast<float*>(plane)[k] = v;
            break;
          case AV_SAMPLE_FMT_S16:
            reinterpret_cast<int16_t*>(plane)[k] =
                static_cast<int16_t>(std::lrint(std::min(v * 32768.0f, 32767.0f)));
            break;
          case AV_SAMPLE_FMT_S32:
            reinterpret_cast<int32_t*>(plane)[k] = static_cast<int32_t>(
                std::llrint(std::min(static_cast<double>(v) * 2147483648.0, 2147483647.0)));
            break;
          default:
            throw Error(kComponent, "unexpected encoder sample format");
        }
      }
    }
    pending_pos += static_cast<size_t>(n) * ch;
    f->pts = audio_next_pts;
    audio_next_pts += n;
    ret = avcodec_send_frame(aenc.get(), f);
    if (ret < 0) Fail("cannot encode audio", ret);
    Drain(aenc.get(), ast);
  }
};

// libx264 at the options' time base, preset and CRF, and its stream (the BGR input is converted
// with BT.601 limited range, and the stream says so, so readers convert back).
void ClipWriter::Impl::OpenVideo() {
  const AVCodec* codec = avcodec_find_encoder_by_name("libx264");
  if (!codec) throw Error(kComponent, "FFmpeg was built without libx264");
  venc.reset(avcodec_alloc_context3(codec));
  AVCodecContext* c = venc.get();
  c->width = options.width;
  c->height = options.height;
  c->pix_fmt = AV_PIX_FMT_YUV420P;
  c->time_base = AVRational{options.video_time_base.num, options.video_time_base.den};
  c->framerate = av_d2q(options.nominal_fps, 1 << 20);
  c->max_b_frames = options.max_b_frames;
  if (options.gop_size > 0) c->gop_size = options.gop_size;
  c->thread_count = options.threads;
  c->colorspace = AVCOL_SPC_SMPTE170M;
  c->color_primaries = AVCOL_PRI_SMPTE170M;
  c->color_trc = AVCOL_TRC_SMPTE170M;
  c->color_range = AVCOL_RANGE_MPEG;
  if (fmt->oformat->flags & AVFMT_GLOBALHEADER) c->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  AVDictionary* opts = nullptr;
  av_dict_set(&opts, "preset", options.preset.c_str(), 0);
  av_dict_set_int(&opts, "crf", options.crf, 0);
  ClearLastLog();
  const int ret = avcodec_open2(c, codec, &opts);
  av_dict_free(&opts);
  if (ret < 0) Fail("cannot open libx264", ret);
  vst = avformat_new_stream(fmt, nullptr);
  avcodec_parameters_from_context(vst->codecpar, c);
  vst->time_base = c->time_base;
  vst->avg_frame_rate = c->framerate;
}

// The audio encoder (AAC or PCM) and its stream; the first sample at audio_t0_s.
void ClipWriter::Impl::OpenAudio() {
  const AVCodec* codec = avcodec_find_encoder_by_name(EncoderName(options.audio_codec));
  if (!codec)
    throw Error(kComponent, StrCat("FFmpeg has no encoder ", EncoderName(options.audio_codec)));
  aenc.reset(avcodec_alloc_context3(codec));
  AVCodecContext* c = aenc.get();
  c->sample_rate = options.sample_rate_hz;
  av_channel_layout_default(&c->ch_layout, options.channels);
  switch (options.audio_codec) {
    case AudioCodec::kAac:
      c->sample_fmt = AV_SAMPLE_FMT_FLTP;
      c->bit_rate = options.audio_bitrate;
      break;
    case AudioCodec::kPcm16:
      c->sample_fmt = AV_SAMPLE_FMT_S16;
      break;
    case AudioCodec::kPcm24:
      c->sample_fmt = AV_SAMPLE_FMT_S32;
      c->bits_per_raw_sample = 24;
      break;
    case AudioCodec::kPcmFloat:
      c->sample_fmt = AV_SAMPLE_FMT_FLT;
      break;
    case AudioCodec::kNone:
      break;
  }
  c->time_base = AVRational{1, options.sample_rate_hz};
  if (fmt->oformat->flags & AVFMT_GLOBALHEADER) c->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  ClearLastLog();
  const int ret = avcodec_open2(c, codec, nullptr);
  if (ret < 0) Fail(StrCat("cannot open the ", codec->name, " encoder"), ret);
  audio_frame_size = c->frame_size > 0 ? c->frame_size : 1024;
  ast = avformat_new_stream(fmt, nullptr);
  avcodec_parameters_from_context(ast->codecpar, c);
  ast->time_base = c->time_base;
  audio_next_pts = std::llround(options.audio_t0_s * options.sample_rate_hz);
}

// Metadata, the file opened (the temporary path) and the container header, with timescales that
// keep every PTS and the edit lists exact.
void ClipWriter::Impl::WriteHeader(int track_timescale_lcm) {
  int ret = 0;
  for (const auto& [key, value] : options.metadata)
    av_dict_set(&fmt->metadata, key.c_str(), value.c_str(), 0);

  AVDictionary* io_opts = nullptr;
  av_dict_set(&io_opts, "protocol_whitelist", "file", 0);
  ret = avio_open2(&fmt->pb, file->temp_path().c_str(), AVIO_FLAG_WRITE, nullptr, &io_opts);
  av_dict_free(&io_opts);
  if (ret < 0) Fail(StrCat("cannot create ", file->temp_path().string()), ret);

  AVDictionary* mux_opts = nullptr;
  const std::string fmt_name = fmt->oformat->name;
  if (fmt_name == "mov" || fmt_name == "mp4" || fmt_name == "ipod") {
    if (options.width > 0)
      av_dict_set_int(&mux_opts, "video_track_timescale", options.video_time_base.den, 0);
    // Edit lists are counted in the movie timescale (default 1000: whole milliseconds); one that
    // every track's timescale divides keeps track starts exact.
    if (track_timescale_lcm > 0 && track_timescale_lcm < (1 << 30)) {
      av_dict_set_int(&mux_opts, "movie_timescale", track_timescale_lcm, 0);
    }
    std::string movflags;
    if (!options.metadata.empty()) movflags += "+use_metadata_tags";
    if (options.faststart) movflags += "+faststart";
    if (!movflags.empty()) av_dict_set(&mux_opts, "movflags", movflags.c_str(), 0);
  }
  ClearLastLog();
  ret = avformat_write_header(fmt, &mux_opts);
  av_dict_free(&mux_opts);
  if (ret < 0) Fail("cannot write the container header", ret);
}

ClipWriter::ClipWriter(const std::filesystem::path& path, const ClipWriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  InstallLogCapture();
  Impl& d = *impl_;
  d.final_path = path;
  d.options = options;
  const AVOutputFormat* ofmt = av_guess_format(nullptr, path.string().c_str(), nullptr);
  if (!ofmt) {
    throw Error(kComponent,
                StrCat(path.string(), ": no container for extension '", path.extension().string(),
                       "' (use .mov or .mp4)"),
                ErrorKind::kUsage);
  }
  d.file = std::make_unique<AtomicFile>(path);
  const int ret =
      avformat_alloc_output_context2(&d.fmt, ofmt, nullptr, d.file->temp_path().c_str());
  if (ret < 0 || !d.fmt) d.Fail("cannot create the container", ret);
  int track_timescale_lcm = 1;
  if (options.width > 0) {
    d.OpenVideo();
    track_timescale_lcm = options.video_time_base.den;
  }
  if (options.audio_codec != AudioCodec::kNone) {
    d.OpenAudio();
    track_timescale_lcm = std::lcm(track_timescale_lcm, options.sample_rate_hz);
  }
  d.WriteHeader(track_timescale_lcm);
}

ClipWriter::~ClipWriter() = default;

const std::filesystem::path& ClipWriter::path() const { return impl_->final_path; }

double ClipWriter::WriteVideoFrame(const cv::Mat& bgr, double pts_s) {
  const TimeBase tb = impl_->options.video_time_base;
  const auto ticks =
      static_cast<int64_t>(std::llround(static_cast<long double>(pts_s) * tb.den / tb.num));
  WriteVideoFrameTicks(bgr, ticks);
  return tb.seconds(ticks);
}

void ClipWriter::WriteVideoFrameTicks(const cv::Mat& bgr, int64_t pts_ticks) {
  Impl& d = *impl_;
  if (!d.venc)
    throw Error(kComponent, StrCat(d.final_path.string(), ": this clip has no video track"),
                ErrorKind::kUsage);
  if (d.finished)
    throw Error(kComponent, StrCat(d.final_path.string(), ": already finished"), ErrorKind::kUsage);
  if (bgr.type() != CV_8UC3 || bgr.cols != d.options.width || bgr.rows != d.options.height) {
    throw Error(kComponent,
                StrCat(d.final_path.string(), ": frame ", d.frames_written, " is ", bgr.cols, "x",
                       bgr.rows, " type ", bgr.type(), "; expected ", d.options.width, "x",
                       d.options.height, " CV_8UC3 (BGR)"),
                ErrorKind::kUsage);
  }
  if (pts_ticks <= d.last_pts) {
    throw Error(kComponent,
                StrCat(d.final_path.string(), ": frame ", d.frames_written, " PTS ", pts_ticks,
                       " (", d.options.video_time_base.str(), ") does not increase past ",
                       d.last_pts, "; use a finer time base"),
                ErrorKind::kUsage);
  }
  AVFrame* f = d.vframe.get();
  if (!f->data[0]) {
    f->format = AV_PIX_FMT_YUV420P;
    f->width = d.options.width;
    f->height = d.options.height;
    const int ret = av_frame_get_buffer(f, 0);
    if (ret < 0) d.Fail("cannot allocate a video frame", ret);
  }
  int ret = av_frame_make_writable(f);
  if (ret < 0) d.Fail("cannot allocate a video frame", ret);
  d.sws.reset(sws_getCachedContext(d.sws.release(), bgr.cols, bgr.rows, AV_PIX_FMT_BGR24, bgr.cols,
                                   bgr.rows, AV_PIX_FMT_YUV420P, SWS_BILINEAR | SWS_ACCURATE_RND,
                                   nullptr, nullptr, nullptr));
  const cv::Mat src = bgr.isContinuous() ? bgr : bgr.clone();
  const uint8_t* src_data[4] = {src.data, nullptr, nullptr, nullptr};
  const int src_stride[4] = {static_cast<int>(src.step[0]), 0, 0, 0};
  sws_scale(d.sws.get(), src_data, src_stride, 0, src.rows, f->data, f->linesize);
  f->pts = pts_ticks;
  ClearLastLog();
  ret = avcodec_send_frame(d.venc.get(), f);
  if (ret < 0) d.Fail(StrCat("cannot encode frame ", d.frames_written), ret);
  d.Drain(d.venc.get(), d.vst);
  d.last_pts = pts_ticks;
  ++d.frames_written;
}

void ClipWriter::WriteAudio(const float* interleaved, int64_t frames) {
  Impl& d = *impl_;
  if (!d.aenc)
    throw Error(kComponent, StrCat(d.final_path.string(), ": this clip has no audio track"),
                ErrorKind::kUsage);
  if (d.finished)
    throw Error(kComponent, StrCat(d.final_path.string(), ": already finished"), ErrorKind::kUsage);
  d.pending.insert(d.pending.end(), interleaved, interleaved + frames * d.options.channels);
  const auto per_frame = static_cast<size_t>(d.audio_frame_size) * d.options.channels;
  while (d.pending.size() - d.pending_pos >= per_frame) d.EncodeAudioFrame(d.audio_frame_size);
  d.pending.erase(d.pending.begin(),
                  d.pending.begin() + static_cast<std::ptrdiff_t>(d.pending_pos));
  d.pending_pos = 0;
}

void ClipWriter::WriteAudio(const std::vector<float>& interleaved) {
  WriteAudio(interleaved.data(),
             static_cast<int64_t>(interleaved.size()) / impl_->options.channels);
}

void ClipWriter::Finish() {
  Impl& d = *impl_;
  if (d.finished) return;
  d.finished = true;
  if (d.aenc) {
    const int rest = static_cast<int>((d.pending.size() - d.pending_pos) / d.options.channels);
    if (rest > 0) d.EncodeAudioFrame(rest);  // the AAC encoder takes a short last frame
    avcodec_send_frame(d.aenc.get(), nullptr);
    d.Drain(d.aenc.get(), d.ast);
  }
  if (d.venc) {
    avcodec_send_frame(d.venc.get(), nullptr);
    d.Drain(d.venc.get(), d.vst);
  }
  ClearLastLog();
  int ret = av_write_trailer(d.fmt);
  if (ret < 0) d.Fail("cannot write the container trailer", ret);
  ret = avio_closep(&d.fmt->pb);
  if (ret < 0) d.Fail("cannot close the file", ret);
  d.file->Commit();
}

}  // namespace avd::media
