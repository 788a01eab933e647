// avd-bench-decode CLIP [--mode bgr|gray] [--repeat N] [--max-size-px N] [--keep]
// [--scale-in-yuv]: decodes every video frame
// and the whole audio track through libavd/media and prints the best wall time as JSON. The
// scripts/bench-decode.sh script compares it with `ffmpeg -i CLIP -f null -` in the same run.
#include <CLI/CLI.hpp>
#include <chrono>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

#include "libavd/cli/tool.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"

int main(int argc, char** argv) {
  std::string clip;
  std::string mode = "bgr";
  int repeat = 3;
  int max_size_px = 0;
  bool keep = false;
  bool scale_in_yuv = false;
  bool skip_loop_filter = false;
  return avd::cli::RunTool(
      "avd-bench-decode", "Time decoding a clip through libavd/media", argc, argv,
      [&](CLI::App& app) {
        app.add_option("clip", clip, "Clip to decode")->required();
        app.add_option("--mode", mode, "Frame output: bgr (what avd-build uses), gray")
            ->check(CLI::IsMember({"bgr", "gray"}));
        app.add_option("--repeat", repeat, "Runs; the best is reported")->check(CLI::Range(1, 100));
        app.add_option("--max-size-px", max_size_px,
                       "Scale so that neither side exceeds this (avd-eval clip: 480; 0 native)")
            ->check(CLI::Range(0, 16384));
        app.add_flag("--keep", keep, "Keep every frame in memory, as avd-eval clip does");
        app.add_flag("--scale-in-yuv", scale_in_yuv, "VideoReaderOptions::scale_in_yuv");
        app.add_flag("--skip-loop-filter", skip_loop_filter,
                     "VideoReaderOptions::skip_loop_filter (H.264 deblocking off)");
      },
      [&] {
        double best_s = std::numeric_limits<double>::infinity();
        int64_t frames = 0;
        int64_t samples = 0;
        for (int r = 0; r < repeat; ++r) {
          const auto t0 = std::chrono::steady_clock::now();
          avd::media::VideoReaderOptions vo;
          vo.pixel_format =
              mode == "gray" ? avd::media::PixelFormat::kGray : avd::media::PixelFormat::kBgr;
          vo.scale_in_yuv = scale_in_yuv;
          vo.skip_loop_filter = skip_loop_filter;
          avd::media::VideoReader reader(clip, vo);
          const cv::Size size =
              avd::media::FitWithin(reader.info().width, reader.info().height, max_size_px);
          if (size != cv::Size(reader.info().width, reader.info().height)) {
            vo.width = size.width;  // as pipeline::LoadClip sizes it
            vo.height = size.height;
            reader.SetOutput(vo);
          }
          avd::media::VideoFrame f;
          std::vector<cv::Mat> kept;
          frames = 0;
          while (reader.Read(&f)) {
            ++frames;
            if (keep) kept.push_back(f.image);
          }
          avd::media::AudioReaderOptions ao;
          ao.mono = true;
          samples = avd::media::ReadAudio(clip, ao).frames();
          best_s = std::min(
              best_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        }
        nlohmann::json j = {{"clip", clip},
                            {"mode", mode},
                            {"frames", frames},
                            {"audio_samples", samples},
                            {"best_s", best_s},
                            {"repeat", repeat},
                            {"max_size_px", max_size_px},
                            {"keep", keep},
                            {"scale_in_yuv", scale_in_yuv},
                            {"skip_loop_filter", skip_loop_filter}};
        std::cout << j.dump() << "\n";
        return 0;
      });
}
