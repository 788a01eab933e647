#include "libavd/cli/probe_command.h"

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "libavd/core/error.h"
#include "libavd/core/format.h"

namespace avd::cli {
namespace {

std::string Signed(double v, int digits) { return Fixed(v, digits, /*sign=*/true); }

}  // namespace

void AddProbeOptions(CLI::App& app, ProbeCommandOptions* o) {
  app.add_option("clip", o->clip, "Clip to probe (MOV, MP4, or any container FFmpeg reads)")
      ->required();
  app.add_flag("--frames", o->frames, "List every video frame: index, PTS, keyframe");
  app.add_flag("--json", o->json, "Print one JSON object (schemas/probe.schema.json)");
  app.add_flag("--no-decode", o->no_decode,
               "Do not decode the video to count decoder errors (faster)");
  app.footer(
      "Examples:\n"
      "  avd-probe IMG_0042.MOV\n"
      "  avd-probe --json --frames IMG_0042.MOV | jq '.frames[10].pts_s'\n");
}

int RunProbe(const ProbeCommandOptions& o, std::ostream& out) {
  media::ProbeOptions popt;
  popt.frames = o.frames;
  popt.decode = !o.no_decode;
  const media::ProbeResult r = media::Probe(o.clip, popt);
  if (o.json) {
    out << media::ProbeToJson(r, o.frames).dump(2) << "\n";
  } else {
    out << FormatProbeText(r, o.frames);
  }
  return 0;
}

std::string FormatProbeText(const media::ProbeResult& r, bool with_frames) {
  std::ostringstream s;
  s << r.path << "\n";
  s << "  container  " << r.format << " (" << r.format_long << "), " << Fixed(r.duration_s, 3)
    << " s, " << r.size_bytes << " bytes\n";
  if (!r.make.empty() || !r.model.empty()) {
    s << "  device     " << r.make << (r.make.empty() ? "" : " ") << r.model;
    if (!r.software.empty()) s << ", software " << r.software;
    if (!r.creation_date.empty()) s << ", created " << r.creation_date;
    s << "\n";
  }
  if (r.video) {
    const media::VideoProbe& v = *r.video;
    s << "  video      #" << v.stream_index << " " << v.codec;
    if (!v.profile.empty()) s << " (" << v.profile << ")";
    s << " " << v.width << "x" << v.height << " " << v.pix_fmt;
    if (v.rotation_deg != 0) s << ", rotation " << v.rotation_deg << " deg";
    s << "\n";
    s << "             time base " << v.time_base.str() << ", " << v.frames << " frames ("
      << v.key_frames << " key), start " << Fixed(v.start_s, 6) << " s, last " << Fixed(v.end_s, 6)
      << " s\n";
    s << "             rate: nominal " << Fixed(v.fps_nominal, 3) << " fps, measured "
      << Fixed(v.fps_measured, 3) << " fps, " << (v.vfr ? "VFR" : "constant") << " (frame "
      << Fixed(v.frame_duration_min_s * 1e3, 3);
    if (v.vfr) s << "-" << Fixed(v.frame_duration_max_s * 1e3, 3);
    s << " ms)\n";
  } else {
    s << "  video      none\n";
  }
  if (r.audio) {
    const media::AudioProbe& a = *r.audio;
    s << "  audio      #" << a.stream_index << " " << a.codec;
    if (!a.profile.empty()) s << " (" << a.profile << ")";
    s << " " << a.sample_rate_hz << " Hz " << a.channel_layout << ", time base "
      << a.time_base.str() << "\n";
    s << "             start " << Fixed(a.start_s, 6) << " s, " << a.samples << " samples ("
      << Fixed(a.duration_s, 3) << " s), priming " << a.skip_start_samples
      << " samples skipped, end padding " << a.skip_end_samples + a.edit_trim_end_samples
      << ", first packet pts " << a.first_packet_pts << "\n";
  } else {
    s << "  audio      none\n";
  }
  if ((r.video && r.video->decoded) || r.audio) {
    const media::DecodeDamage none;
    const media::DecodeDamage& vd = r.video ? r.video->damage : none;
    const media::DecodeDamage& ad = r.audio ? r.audio->damage : none;
    s << "  decode     ";
    if (r.decode_errors() == 0) {
      s << "clean";
      if (r.video && r.video->decoded)
        s << " (" << r.video->decoded_frames << " video frames decoded)";
    } else {
      s << "DAMAGED: video " << vd.damaged_frames << " frame(s) concealed, " << vd.refused_packets
        << " packet(s) refused; audio " << ad.damaged_frames << " frame(s) concealed, "
        << ad.refused_packets << " packet(s) refused";
    }
    s << "\n";
  }
  if (const auto off = r.av_offset_s()) {
    s << "  offset     audio start - video start = " << Signed(*off, 6) << " s ("
      << Signed(*off * 1e3, 3) << " ms)\n";
  }
  for (const std::string& w : r.warnings) s << "warning: " << w << "\n";
  if (with_frames && r.video) {
    s << "  frames     index  pts       pts_s        key\n";
    for (size_t i = 0; i < r.video->timestamps.size(); ++i) {
      const media::FrameTimestamp& t = r.video->timestamps[i];
      char line[128];
      std::snprintf(line, sizeof(line), "             %5zu  %-8lld  %.6f  %s\n", i,
                    static_cast<long long>(t.pts), t.pts_s, t.key ? "K" : "");
      s << line;
    }
  }
  return s.str();
}

}  // namespace avd::cli
