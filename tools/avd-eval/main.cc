// avd-eval calibrate|run|score|clip: the FBDepth pipeline as an evaluation harness.
#include <iostream>

#include "libavd/cli/eval_command.h"
#include "libavd/cli/tool.h"

int main(int argc, char** argv) {
  avd::cli::EvalCommandOptions options;
  return avd::cli::RunTool(
      "avd-eval",
      "Run the FBDepth pipeline (event -> frame -> ms-level timing -> audio onset -> depth) over a "
      "dataset split, score any model's predictions, or measure one clip.",
      argc, argv, [&](CLI::App& app) { avd::cli::AddEvalOptions(app, &options); },
      [&] { return avd::cli::RunEval(options, std::cout); });
}
