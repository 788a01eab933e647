#include "libavd/media/audio_reader.h"

extern "C" {
#include <libavutil/channel_layout.h>
#include <libavutil/intreadwrite.h>
#include <libavutil/opt.h>
}

#include <cmath>
#include <cstring>
#include <string>
#include <utility>

#include "libavd/core/error.h"
#include "libavd/media/ffmpeg_util.h"

namespace avd::media {
namespace {
constexpr const char* kComponent = "media.audio";
using internal::AvErrorText;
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
using internal::SwrPtr;
using internal::TicksToSeconds;

// Converts one decoded frame to interleaved float at its own rate and layout.
void AppendFloat(const AVFrame* f, int channels, std::vector<float>* out) {
  const auto fmt = static_cast<AVSampleFormat>(f->format);
  const int n = f->nb_samples;
  const size_t base = out->size();
  out->resize(base + static_cast<size_t>(n) * channels);
  float* dst = out->data() + base;
  const bool planar = av_sample_fmt_is_planar(fmt);
  for (int c = 0; c < channels; ++c) {
    const uint8_t* plane = planar ? f->extended_data[c] : f->extended_data[0];
    for (int i = 0; i < n; ++i) {
      const int k = planar ? i : i * channels + c;
      float v = 0.0f;
      switch (av_get_packed_sample_fmt(fmt)) {
        case AV_SAMPLE_FMT_FLT:
          v = reinterpret_cast<const float*>(plane)[k];
          break;
        case AV_SAMPLE_FMT_DBL:
          v = static_cast<float>(reinterpret_cast<const double*>(plane)[k]);
          break;
        case AV_SAMPLE_FMT_S16:
          v = reinterpret_cast<const int16_t*>(plane)[k] / 32768.0f;
          break;
        case AV_SAMPLE_FMT_S32:
          v = static_cast<float>(reinterpret_cast<const int32_t*>(plane)[k] / 2147483648.0);
          break;
        case AV_SAMPLE_FMT_S64:
          v = static_cast<float>(static_cast<double>(reinterpret_cast<const int64_t*>(plane)[k]) /
                                 9223372036854775808.0);
          break;
        case AV_SAMPLE_FMT_U8:
          v = (plane[k] - 128) / 128.0f;
          break;
        default:
          throw Error(kComponent,
                      StrCat("unsupported sample format ", av_get_sample_fmt_name(fmt)));
      }
      dst[static_cast<size_t>(i) * channels + c] = v;
    }
  }
}
}  // namespace

void AudioReaderOptions::Check() const {
  CheckOption(sample_rate_hz >= 0 && sample_rate_hz <= 768000, kComponent,
              "sample_rate_hz must be 0 (native) or a rate up to 768000");
}

namespace {
// What the stream says of itself before any packet is decoded.
AudioStreamInfo DescribeStream(const OpenedStream& as, const std::string& path) {
  const AVCodecContext* dec = as.codec.get();
  AudioStreamInfo info;
  info.stream_index = as.index;
  info.codec = avcodec_get_name(as.stream->codecpar->codec_id);
  if (const char* prof =
          avcodec_profile_name(as.stream->codecpar->codec_id, as.stream->codecpar->profile)) {
    info.profile = prof;
  }
  info.sample_rate_hz = dec->sample_rate;
  info.channels = dec->ch_layout.nb_channels;
  char layout[128] = {};
  av_channel_layout_describe(&dec->ch_layout, layout, sizeof(layout));
  info.channel_layout = layout;
  info.time_base = TimeBase{as.stream->time_base.num, as.stream->time_base.den};
  info.initial_padding = as.stream->codecpar->initial_padding;
  if (info.sample_rate_hz <= 0 || info.channels <= 0) {
    throw Error(kComponent,
                StrCat(path, ": audio stream #", as.index, " has no sample rate or channels"));
  }
  return info;
}

// Decoded frames laid on the sample clock. The first frame's timestamp is the buffer's start;
// after it, timestamps rule: a jump forward is silence, a step back overlaps.
class SampleClock {
 public:
  SampleClock(const AVRational& tb, AudioStreamInfo* info, AudioBuffer* buf, std::string path)
      : tb_(tb),
        sample_tb_{1, info->sample_rate_hz},
        info_(info),
        buf_(buf),
        path_(std::move(path)) {}

  void Take(const AVFrame* frame) {
    const int64_t ts =
        frame->best_effort_timestamp != AV_NOPTS_VALUE ? frame->best_effort_timestamp : frame->pts;
    if (frame->ch_layout.nb_channels != info_->channels ||
        frame->sample_rate != info_->sample_rate_hz) {
      throw Error(kComponent, StrCat(path_,
                                     ": audio changes its channels or rate mid-stream, which "
                                     "the suite does not support"));
    }
    if (!have_t0_) {
      have_t0_ = true;
      t0_samples_ = ts != AV_NOPTS_VALUE ? av_rescale_q(ts, tb_, sample_tb_) : 0;
      buf_->t0_s = ts != AV_NOPTS_VALUE ? TicksToSeconds(ts, tb_) : 0.0;
    } else if (ts != AV_NOPTS_VALUE) {
      const int64_t expected = t0_samples_ + consumed_ + buf_->frames();
      const int64_t at = av_rescale_q(ts, tb_, sample_tb_);
      if (at > expected + 1) {
        const int64_t gap = at - expected;
        info_->gap_samples += gap;
        buf_->samples.resize(buf_->samples.size() + static_cast<size_t>(gap) * info_->channels,
                             0.0f);
      } else if (at < expected - 1) {
        const int64_t overlap = std::min<int64_t>(expected - at, frame->nb_samples);
        info_->overlap_samples += overlap;
        std::vector<float> tmp;
        AppendFloat(frame, info_->channels, &tmp);
        buf_->samples.insert(buf_->samples.end(), tmp.begin() + overlap * info_->channels,
                             tmp.end());
        return;
      }
    }
    AppendFloat(frame, info_->channels, &buf_->samples);
  }

  // MOV/MP4: the edit list says where the track ends (encoder padding lies beyond it), which
  // FFmpeg's demuxer applies only to whole packets; QuickTime plays exactly the edit.
  void TrimToEdit(const AVFormatContext* fmt, const AVStream* stream) {
    const std::string fmt_name = fmt->iformat->name;
    if (fmt_name.find("mov") == std::string::npos || stream->duration == AV_NOPTS_VALUE ||
        stream->duration <= 0 || !have_t0_)
      return;
    const int64_t start = stream->start_time != AV_NOPTS_VALUE ? stream->start_time : 0;
    const int64_t end_samples = av_rescale_q(start + stream->duration, tb_, sample_tb_);
    const int64_t keep = end_samples - t0_samples_ - consumed_;
    if (keep >= 0 && keep < buf_->frames()) {
      info_->edit_trim_end_samples = buf_->frames() - keep;
      buf_->samples.resize(static_cast<size_t>(keep) * info_->channels);
    }
  }

  // The caller took `frames` from the buffer's front (AudioBlockReader).
  void Consume(int64_t frames) { consumed_ += frames; }

 private:
  AVRational tb_, sample_tb_;
  AudioStreamInfo* info_;
  AudioBuffer* buf_;
  std::string path_;
  bool have_t0_ = false;
  int64_t t0_samples_ = 0;  // first sample, in samples at the native rate
  int64_t consumed_ = 0;    // frames taken from the buffer's front since
};

// Per packet: the priming and padding samples it asks the decoder to skip
// (AV_PKT_DATA_SKIP_SAMPLES), counted in `info`.
void NoteSkipSamples(const AVPacket* pkt, AudioStreamInfo* info) {
  size_t sd_size = 0;
  if (const uint8_t* sd = av_packet_get_side_data(pkt, AV_PKT_DATA_SKIP_SAMPLES, &sd_size);
      sd && sd_size >= 8) {
    info->skip_start_samples += AV_RL32(sd);
    info->skip_end_samples += AV_RL32(sd + 4);
  }
}

// A packet the decoder refused (`ret`): skipped and counted; the next frame's timestamp keeps
// the clock.
void NoteRefusedPacket(int ret, int64_t pos, const std::string& path, AudioStreamInfo* info) {
  if (ret == AVERROR(ENOMEM))
    throw Error(kComponent, StrCat(path, ": out of memory while decoding audio"));
  ++info->damage.refused_packets;
  if (info->damage.first.empty()) {
    info->damage.first =
        StrCat("audio packet at byte ", pos, " refused: ", AvErrorText(ret), " ", LastLog());
  }
}

// The decoding of one audio stream onto its sample clock, a frame at a time (ReadAudio whole,
// AudioBlockReader in blocks).
struct AudioReaderState {
  AudioReaderState(const std::string& p, bool reserve_whole)
      : path(p),
        fmt(OpenInput(p, kComponent)),
        as(OpenDecoder(fmt.get(), AVMEDIA_TYPE_AUDIO, p, kComponent, 1)),
        info(DescribeStream(as, p)),
        clock(as.stream->time_base, &info, &buf, p) {
    for (unsigned i = 0; i < fmt->nb_streams; ++i) {
      if (static_cast<int>(i) != as.index) fmt->streams[i]->discard = AVDISCARD_ALL;
    }
    buf.sample_rate_hz = info.sample_rate_hz;
    buf.channels = info.channels;
    // The whole track's room at once where the container says how long it is (plus a second):
    // a vector grown by doubling holds up to twice a long recording's samples while it grows.
    if (reserve_whole && as.stream->duration > 0) {
      const double seconds =
          static_cast<double>(as.stream->duration) * av_q2d(as.stream->time_base);
      if (seconds > 0 && seconds < 24 * 3600)
        buf.samples.reserve(static_cast<size_t>((seconds + 1) * info.sample_rate_hz) *
                            static_cast<size_t>(info.channels));
    }
  }

  // Decodes until a frame lands on the clock; false at the end of the stream (the MOV edit's
  // end then applied to what is buffered).
  bool DecodeSome() {
    AVCodecContext* dec = as.codec.get();
    while (!ended) {
      int ret = avcodec_receive_frame(dec, frame.get());
      if (ret == 0) {
        if (frame->decode_error_flags != 0 || (frame->flags & AV_FRAME_FLAG_CORRUPT)) {
          ++info.damage.damaged_frames;
          if (info.damage.first.empty())
            info.damage.first = "audio frame decoded with errors concealed";
        }
        clock.Take(frame.get());
        av_frame_unref(frame.get());
        return true;
      }
      if (ret == AVERROR_EOF || (ret == AVERROR(EAGAIN) && flushing)) break;
      if (ret != AVERROR(EAGAIN)) {
        throw Error(kComponent,
                    StrCat(path, ": audio decoding failed: ", AvErrorText(ret), " ", LastLog()));
      }
      if (!ReadPacket(fmt.get(), pkt.get(), path, kComponent)) {
        flushing = true;
        avcodec_send_packet(dec, nullptr);
        continue;
      }
      if (pkt->stream_index != as.index) {
        av_packet_unref(pkt.get());
        continue;
      }
      if (first_packet) {
        first_packet = false;
        info.first_packet_pts = pkt->pts != AV_NOPTS_VALUE ? pkt->pts : pkt->dts;
      }
      NoteSkipSamples(pkt.get(), &info);
      ret = avcodec_send_packet(dec, pkt.get());
      const int64_t pos = pkt->pos;
      av_packet_unref(pkt.get());
      if (ret < 0 && ret != AVERROR(EAGAIN)) NoteRefusedPacket(ret, pos, path, &info);
    }
    if (!ended) {
      ended = true;
      clock.TrimToEdit(fmt.get(), as.stream);
    }
    return false;
  }

  std::string path;
  FormatPtr fmt;
  OpenedStream as;
  AudioStreamInfo info;
  AudioBuffer buf;
  SampleClock clock;
  PacketPtr pkt = MakePacket();
  FramePtr frame = MakeFrame();
  bool flushing = false, first_packet = true, ended = false;
};

}  // namespace

AudioBuffer ReadAudio(const std::string& path, const AudioReaderOptions& options,
                      AudioStreamInfo* info_out) {
  options.Check();
  AudioReaderState st(path, /*reserve_whole=*/true);
  while (st.DecodeSome()) {
  }
  if (info_out) *info_out = st.info;
  AudioBuffer buf = std::move(st.buf);
  if (options.mono && buf.channels > 1) buf = DownmixMono(buf);
  if (options.sample_rate_hz > 0 && options.sample_rate_hz != buf.sample_rate_hz) {
    buf = Resample(buf, options.sample_rate_hz);
  }
  return buf;
}

struct AudioBlockReader::Impl {
  explicit Impl(const std::string& path) : st(path, /*reserve_whole=*/false) {}
  AudioReaderState st;
};

AudioBlockReader::AudioBlockReader(const std::string& path) : impl_(std::make_unique<Impl>(path)) {}
AudioBlockReader::~AudioBlockReader() = default;

const AudioStreamInfo& AudioBlockReader::info() const { return impl_->st.info; }

bool AudioBlockReader::Next(int64_t block_frames, AudioBuffer* block) {
  AudioReaderState& st = impl_->st;
  // Held back until the end is known: the edit's end trims up to the encoder's padding, and an
  // overlapping frame drops what it repeats (both well under a second).
  const int64_t hold = st.info.sample_rate_hz;
  while (!st.ended && st.buf.frames() < block_frames + hold) st.DecodeSome();
  const int64_t n = std::min(
      block_frames, st.ended ? st.buf.frames() : std::max<int64_t>(0, st.buf.frames() - hold));
  if (n <= 0) return false;
  const int ch = st.buf.channels;
  block->sample_rate_hz = st.buf.sample_rate_hz;
  block->channels = 1;
  block->t0_s = st.buf.t0_s;
  block->samples.resize(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    double sum = 0;
    for (int c = 0; c < ch; ++c) sum += st.buf.samples[static_cast<size_t>(i * ch + c)];
    block->samples[static_cast<size_t>(i)] = static_cast<float>(sum / ch);
  }
  st.buf.samples.erase(st.buf.samples.begin(), st.buf.samples.begin() + n * ch);
  st.clock.Consume(n);
  st.buf.t0_s += static_cast<double>(n) / st.buf.sample_rate_hz;
  return true;
}

AudioBuffer DownmixMono(const AudioBuffer& in) {
  AudioBuffer out;
  out.sample_rate_hz = in.sample_rate_hz;
  out.channels = 1;
  out.t0_s = in.t0_s;
  const int64_t n = in.frames();
  out.samples.resize(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    double sum = 0.0;
    for (int c = 0; c < in.channels; ++c)
      sum += in.samples[static_cast<size_t>(i * in.channels + c)];
    out.samples[static_cast<size_t>(i)] = static_cast<float>(sum / in.channels);
  }
  return out;
}

AudioBuffer Resample(const AudioBuffer& in, int rate_hz) {
  if (rate_hz <= 0) throw Error(kComponent, "resample: rate must be > 0", ErrorKind::kUsage);
  if (in.channels <= 0 || in.sample_rate_hz <= 0) throw Error(kComponent, "resample: empty input");
  AudioBuffer out;
  out.sample_rate_hz = rate_hz;
  out.channels = in.channels;
  out.t0_s = in.t0_s;
  if (rate_hz == in.sample_rate_hz) {
    out.samples = in.samples;
    return out;
  }
  AVChannelLayout layout;
  av_channel_layout_default(&layout, in.channels);
  SwrContext* raw = nullptr;
  int ret = swr_alloc_set_opts2(&raw, &layout, AV_SAMPLE_FMT_FLT, rate_hz, &layout,
                                AV_SAMPLE_FMT_FLT, in.sample_rate_hz, 0, nullptr);
  SwrPtr swr(raw);
  if (ret < 0 || !swr)
    throw Error(kComponent, StrCat("resample: cannot set up swresample: ", AvErrorText(ret)));
  // A longer filter than the default keeps an impact's onset sharp after resampling.
  av_opt_set_int(swr.get(), "filter_size", 64, 0);
  av_opt_set_double(swr.get(), "cutoff", 0.97, 0);
  ret = swr_init(swr.get());
  if (ret < 0) throw Error(kComponent, StrCat("resample: swr_init failed: ", AvErrorText(ret)));

  const int64_t n_in = in.frames();
  const int64_t n_out_total = av_rescale_rnd(n_in, rate_hz, in.sample_rate_hz, AV_ROUND_UP);
  std::vector<float> res(static_cast<size_t>(n_out_total + 4096) * in.channels);
  int64_t written = 0;
  const uint8_t* src[1] = {reinterpret_cast<const uint8_t*>(in.samples.data())};
  auto convert = [&](const uint8_t** s, int n) {
    uint8_t* dst[1] = {reinterpret_cast<uint8_t*>(res.data() + written * in.channels)};
    const int cap = static_cast<int>(static_cast<int64_t>(res.size()) / in.channels - written);
    const int got = swr_convert(swr.get(), dst, cap, s, n);
    if (got < 0)
      throw Error(kComponent, StrCat("resample: swr_convert failed: ", AvErrorText(got)));
    written += got;
  };
  convert(src, static_cast<int>(n_in));
  convert(nullptr, 0);  // flush the filter's tail
  res.resize(static_cast<size_t>(written) * in.channels);
  // swresample emits sample k at input time k/rate_out after its filter delay; it is aligned
  // already (checked by the media tests), so we only trim to the expected length.
  if (written > n_out_total) res.resize(static_cast<size_t>(n_out_total) * in.channels);
  out.samples = std::move(res);
  return out;
}

}  // namespace avd::media
