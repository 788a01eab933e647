// Uses the installed suite as a library: a statistic, an event record, the version.
#include <cstdio>

#include "libavd/core/stats.h"
#include "libavd/core/version.h"
#include "libavd/dataset/event_record.h"

int main() {
  avd::dataset::EventRecord e;
  e.sequence = "s.clip_000";
  e.range_m = avd::Median({10.0, 30.0});
  const avd::dataset::EventRecord back = avd::dataset::FromRow(avd::dataset::ToRow(e));
  std::printf("avd %s: %s at %.1f m\n", avd::VersionString().c_str(), back.sequence.c_str(),
              back.range_m);
  return back == e ? 0 : 1;
}
