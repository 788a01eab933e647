// Internal to avd_media: RAII wrappers around FFmpeg objects, error text, and the one place
// where inputs are opened (local files only, refusing demuxers that would open other files or
// URLs). Not included by other modules: FFmpeg stays an implementation detail of media.
#pragma once

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/avutil.h>
#include <libswresample/swresample.h>
#include <libswscale/swscale.h>
}

#include <memory>
#include <string>
#include <string_view>

namespace avd::media::internal {

struct FormatCloser {
  void operator()(AVFormatContext* ctx) const;
};
struct CodecCloser {
  void operator()(AVCodecContext* ctx) const { avcodec_free_context(&ctx); }
};
struct FrameCloser {
  void operator()(AVFrame* f) const { av_frame_free(&f); }
};
struct PacketCloser {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};
struct SwsCloser {
  void operator()(SwsContext* s) const { sws_freeContext(s); }
};
struct SwrCloser {
  void operator()(SwrContext* s) const { swr_free(&s); }
};
using FormatPtr = std::unique_ptr<AVFormatContext, FormatCloser>;
using CodecPtr = std::unique_ptr<AVCodecContext, CodecCloser>;
using FramePtr = std::unique_ptr<AVFrame, FrameCloser>;
using PacketPtr = std::unique_ptr<AVPacket, PacketCloser>;
using SwsPtr = std::unique_ptr<SwsContext, SwsCloser>;
using SwrPtr = std::unique_ptr<SwrContext, SwrCloser>;

FramePtr MakeFrame();
PacketPtr MakePacket();

// "Invalid data found when processing input" for an AVERROR code.
std::string AvErrorText(int errnum);

// FFmpeg's own log is silenced (it would print on every clip); its last error-level message is
// kept per thread so that our Error can quote it. Clear before a call, read after it failed.
void InstallLogCapture();
void ClearLastLog();
std::string LastLog();

// Rejects what is not a local, non-empty regular file, before FFmpeg sees it: URLs and protocol
// prefixes ("http://", "concat:", "pipe:"), missing paths, directories, zero-byte files.
void CheckLocalFile(const std::string& path, std::string_view component);

// Opens a local media file for demuxing with the protocol whitelist "file" and reads its stream
// info. Refuses playlist/script demuxers (hls, dash, concat, sdp, image2 patterns, ...). Errors
// say whether the file is truncated (a MOV/MP4 without its 'moov' box) or not media at all.
FormatPtr OpenInput(const std::string& path, std::string_view component);

// Opens the best stream of `type` and its decoder, with pkt_timebase set so that skip_samples
// adjusts timestamps. Errors: no such stream (listing the streams there are), unknown codec.
struct OpenedStream {
  int index = -1;
  AVStream* stream = nullptr;
  CodecPtr codec;
};
OpenedStream OpenDecoder(AVFormatContext* fmt, AVMediaType type, const std::string& path,
                         std::string_view component, int threads);

// av_read_frame() for the readers: true with a packet, false at the end of the file; any other
// failure is an Error naming the file and the byte where demuxing stopped.
bool ReadPacket(AVFormatContext* fmt, AVPacket* pkt, const std::string& path,
                std::string_view component);

// "video h264, audio aac, data none" — for messages.
std::string DescribeStreams(const AVFormatContext* fmt);

// Seconds of `ts` ticks in `tb`.
inline double TicksToSeconds(int64_t ts, AVRational tb) {
  return static_cast<double>(ts) * tb.num / tb.den;
}

}  // namespace avd::media::internal
