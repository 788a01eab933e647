#include "libavd/media/ffmpeg_util.h"

#include <algorithm>
#include <array>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <regex>

#include "libavd/core/error.h"

namespace fs = std::filesystem;

namespace avd::media::internal {
namespace {

thread_local std::string t_last_log;

void LogCallback(void* avcl, int level, const char* fmt, va_list vl) {
  if (level > AV_LOG_ERROR) return;
  std::array<char, 1024> line{};
  int print_prefix = 0;  // no "[mov,mp4,... @ 0x55...]" in our messages
  av_log_format_line2(avcl, level, fmt, vl, line.data(), static_cast<int>(line.size()),
                      &print_prefix);
  std::string text(line.data());
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  if (!text.empty()) t_last_log = text;
}

// Demuxers that read other files or network resources named inside the input.
constexpr std::array<const char*, 11> kRefusedDemuxers = {
    "hls", "dash",     "concat",     "sdp", "rtsp", "rtp", "image2", "webm_dash_manifest",
    "imf", "avisynth", "vapoursynth"};

// True when the file starts like a MOV/MP4: a box header whose type is one that opens such files.
bool LooksLikeIsoBmff(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return false;
  unsigned char head[8] = {};
  const size_t n = std::fread(head, 1, sizeof(head), f);
  std::fclose(f);
  if (n < 8) return false;
  const std::string type(reinterpret_cast<const char*>(head + 4), 4);
  for (const char* t :
       {"ftyp", "moov", "mdat", "wide", "free", "skip", "pnot", "uuid", "styp", "sidx"}) {
    if (type == t) return true;
  }
  return false;
}

// Where a MOV/MP4's top-level 'moov' box runs past the end of the file (a copy cut inside the
// index, which FFmpeg half-parses into streams with no codec): its offset and declared size.
bool MoovCutShort(const std::string& path, uint64_t file_size, uint64_t* at, uint64_t* size) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return false;
  uint64_t pos = 0;
  bool cut = false;
  for (int boxes = 0; boxes < 1000 && pos + 8 <= file_size; ++boxes) {
    unsigned char h[16] = {};
    if (std::fseek(f, static_cast<long>(pos), SEEK_SET) != 0 || std::fread(h, 1, 8, f) != 8) break;
    uint64_t n = (uint64_t{h[0]} << 24) | (uint64_t{h[1]} << 16) | (uint64_t{h[2]} << 8) | h[3];
    if (n == 1) {  // 64-bit size after the type
      if (std::fread(h + 8, 1, 8, f) != 8) break;
      n = 0;
      for (int k = 8; k < 16; ++k) n = (n << 8) | h[k];
    } else if (n == 0) {
      n = file_size - pos;  // to the end of the file
    }
    if (n < 8) break;
    if (std::memcmp(h + 4, "moov", 4) == 0 && pos + n > file_size) {
      *at = pos;
      *size = n;
      cut = true;
      break;
    }
    pos += n;
  }
  std::fclose(f);
  return cut;
}

}  // namespace

void FormatCloser::operator()(AVFormatContext* ctx) const { avformat_close_input(&ctx); }

FramePtr MakeFrame() {
  FramePtr f(av_frame_alloc());
  if (!f) throw Error("media", "out of memory (av_frame_alloc)");
  return f;
}

PacketPtr MakePacket() {
  PacketPtr p(av_packet_alloc());
  if (!p) throw Error("media", "out of memory (av_packet_alloc)");
  return p;
}

std::string AvErrorText(int errnum) {
  std::array<char, AV_ERROR_MAX_STRING_SIZE> buf{};
  av_strerror(errnum, buf.data(), buf.size());
  return buf.data();
}

void InstallLogCapture() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_callback(&LogCallback); });
}

void ClearLastLog() { t_last_log.clear(); }
std::string LastLog() { return t_last_log; }

void CheckLocalFile(const std::string& path, std::string_view component) {
  const std::string comp(component);
  if (path.empty()) throw Error(comp, "empty path");
  std::error_code ec;
  const bool exists = fs::exists(path, ec);
  // "http://host/x", "concat:a|b", "pipe:0", "subfile,,start,0,,:x": a scheme followed by ':' is a
  // protocol, unless a local file of that very name exists (then it is opened as that file, never
  // as a protocol).
  static const std::regex kScheme("^[A-Za-z][A-Za-z0-9+.\\-]*(:|,[^/]*:)");
  std::smatch m;
  if (!exists && std::regex_search(path, m, kScheme) && m.length(0) > 2) {
    throw Error(comp, StrCat(path, ": not a local file: URLs and protocols ('", m.str(0),
                             "') are never opened; give the path of a file on disk"));
  }
  if (!exists) throw Error(comp, StrCat(path, ": no such file"));
  if (fs::is_directory(path, ec))
    throw Error(comp, StrCat(path, ": is a directory, not a media file"));
  if (!fs::is_regular_file(path, ec)) throw Error(comp, StrCat(path, ": not a regular file"));
  const auto size = fs::file_size(path, ec);
  if (ec) throw Error(comp, StrCat(path, ": cannot read its size: ", ec.message()));
  if (size == 0) throw Error(comp, StrCat(path, ": file is empty (0 bytes)"));
}

std::string DescribeStreams(const AVFormatContext* fmt) {
  std::string out;
  for (unsigned i = 0; i < fmt->nb_streams; ++i) {
    const AVCodecParameters* par = fmt->streams[i]->codecpar;
    const char* type = av_get_media_type_string(par->codec_type);
    if (!out.empty()) out += ", ";
    out += StrCat("#", i, " ", type ? type : "unknown", " ", avcodec_get_name(par->codec_id));
  }
  return out.empty() ? "no streams" : out;
}

FormatPtr OpenInput(const std::string& path, std::string_view component) {
  const std::string comp(component);
  InstallLogCapture();
  CheckLocalFile(path, component);
  // "file:" + absolute path: whatever the name looks like, FFmpeg opens exactly this file.
  const std::string url = "file:" + fs::absolute(path).string();
  const auto file_size = fs::file_size(path);

  AVDictionary* io_opts = nullptr;
  av_dict_set(&io_opts, "protocol_whitelist", "file", 0);
  AVIOContext* probe_io = nullptr;
  ClearLastLog();
  int ret = avio_open2(&probe_io, url.c_str(), AVIO_FLAG_READ, nullptr, &io_opts);
  av_dict_free(&io_opts);
  if (ret < 0) throw Error(comp, StrCat(path, ": cannot open: ", AvErrorText(ret)));
  const AVInputFormat* ifmt = nullptr;
  ret = av_probe_input_buffer2(probe_io, &ifmt, url.c_str(), nullptr, 0, 0);
  avio_closep(&probe_io);
  if (ret < 0 || ifmt == nullptr) {
    throw Error(comp, StrCat(path, ": not a media file (FFmpeg recognises no container in its ",
                             file_size, " bytes)"));
  }
  for (const char* refused : kRefusedDemuxers) {
    if (std::string_view(ifmt->name) == refused) {
      throw Error(comp, StrCat(path, ": container '", ifmt->name,
                               "' is refused: it names other files or URLs to read"));
    }
  }

  AVFormatContext* raw = avformat_alloc_context();
  if (!raw) throw Error(comp, "out of memory (avformat_alloc_context)");
  AVDictionary* opts = nullptr;
  av_dict_set(&opts, "protocol_whitelist", "file", 0);
  ClearLastLog();
  ret = avformat_open_input(&raw, url.c_str(), ifmt, &opts);
  av_dict_free(&opts);
  if (ret < 0) {
    const std::string detail = LastLog();
    const std::string name = ifmt->name;
    if (name.find("mov") != std::string::npos && !LooksLikeIsoBmff(path)) {
      throw Error(comp, StrCat(path, ": not a media file (no MOV/MP4 box at byte 0; the name says ",
                               fs::path(path).extension().string(), ", the bytes do not)"));
    }
    if (name.find("mov") != std::string::npos) {
      throw Error(comp, StrCat(path, ": truncated or incomplete ", "MOV/MP4 (", file_size,
                               " bytes): ", detail.empty() ? AvErrorText(ret) : detail,
                               " (a recording that was not finalised has no 'moov' box)"));
    }
    throw Error(comp, StrCat(path, ": cannot read ", name,
                             " container: ", detail.empty() ? AvErrorText(ret) : detail));
  }
  FormatPtr fmt(raw);
  uint64_t moov_at = 0, moov_size = 0;
  if (std::string_view(ifmt->name).find("mov") != std::string_view::npos &&
      MoovCutShort(path, file_size, &moov_at, &moov_size)) {
    throw Error(comp, StrCat(path, ": truncated file: its 'moov' box (the index) at byte ", moov_at,
                             " declares ", moov_size, " bytes but the file ends at byte ",
                             file_size, " (an incomplete copy)"));
  }
  // A MOV/MP4 with its index at the front but its media cut short would otherwise just end
  // early: the sample table says where every sample lies, so compare it with the file size.
  for (unsigned i = 0; i < fmt->nb_streams; ++i) {
    AVStream* st = fmt->streams[i];
    const int n = avformat_index_get_entries_count(st);
    int64_t end = 0;
    for (int k = 0; k < n; ++k) {
      const AVIndexEntry* e = avformat_index_get_entry(st, k);
      end = std::max<int64_t>(end, e->pos + e->size);
    }
    if (end > static_cast<int64_t>(file_size)) {
      throw Error(
          comp, StrCat(path, ": truncated file: stream #", i, "'s sample table reaches byte ", end,
                       " but the file ends at byte ", file_size, " (an incomplete copy)"));
    }
  }
  ClearLastLog();
  ret = avformat_find_stream_info(fmt.get(), nullptr);
  if (ret < 0) {
    throw Error(comp,
                StrCat(path, ": cannot read stream info: ", AvErrorText(ret), " ", LastLog()));
  }
  return fmt;
}

bool ReadPacket(AVFormatContext* fmt, AVPacket* pkt, const std::string& path,
                std::string_view component) {
  ClearLastLog();
  const int ret = av_read_frame(fmt, pkt);
  if (ret == AVERROR_EOF) return false;
  if (ret < 0) {
    const int64_t offset = fmt->pb ? avio_tell(fmt->pb) : -1;
    throw Error(std::string(component),
                StrCat(path, ": truncated or corrupt file: demuxing stopped at byte ", offset, ": ",
                       AvErrorText(ret), LastLog().empty() ? "" : " (" + LastLog() + ")"));
  }
  return true;
}

OpenedStream OpenDecoder(AVFormatContext* fmt, AVMediaType type, const std::string& path,
                         std::string_view component, int threads) {
  const std::string comp(component);
  const char* type_name = av_get_media_type_string(type);
  const AVCodec* decoder = nullptr;
  const int idx = av_find_best_stream(fmt, type, -1, -1, &decoder, 0);
  if (idx == AVERROR_STREAM_NOT_FOUND || idx < 0) {
    bool present = false;
    int first = -1;
    for (unsigned i = 0; i < fmt->nb_streams; ++i) {
      if (fmt->streams[i]->codecpar->codec_type == type) {
        present = true;
        if (first < 0) first = static_cast<int>(i);
      }
    }
    if (!present) {
      throw Error(comp, StrCat(path, ": no ", type_name,
                               " stream (the file has: ", DescribeStreams(fmt), ")"));
    }
    const AVCodecParameters* par = fmt->streams[first]->codecpar;
    char tag[AV_FOURCC_MAX_STRING_SIZE] = {};
    av_fourcc_make_string(tag, par->codec_tag);
    throw Error(comp, StrCat(path, ": unknown codec: ", type_name, " stream #", first,
                             " has codec '", avcodec_get_name(par->codec_id), "' (tag '", tag,
                             "') which FFmpeg cannot decode"));
  }
  OpenedStream out;
  out.index = idx;
  out.stream = fmt->streams[idx];
  out.codec.reset(avcodec_alloc_context3(decoder));
  if (!out.codec) throw Error(comp, "out of memory (avcodec_alloc_context3)");
  int ret = avcodec_parameters_to_context(out.codec.get(), out.stream->codecpar);
  if (ret < 0) throw Error(comp, StrCat(path, ": bad codec parameters: ", AvErrorText(ret)));
  // Needed for skip_samples (AAC priming) to shift the decoded frames' timestamps.
  out.codec->pkt_timebase = out.stream->time_base;
  if (type == AVMEDIA_TYPE_VIDEO) {
    out.codec->thread_count = threads;
    out.codec->thread_type = FF_THREAD_FRAME | FF_THREAD_SLICE;
  }
  ClearLastLog();
  ret = avcodec_open2(out.codec.get(), decoder, nullptr);
  if (ret < 0) {
    throw Error(comp, StrCat(path, ": cannot open ", decoder->name, " decoder: ", AvErrorText(ret),
                             " ", LastLog()));
  }
  return out;
}

}  // namespace avd::media::internal
