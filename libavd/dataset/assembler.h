// Writes a dataset folder (docs/dataset.md): the three split files filled sequence by sequence
// from per-sequence entry files, in the order Add() is called (so the bytes never depend on which
// worker finished first), then each split's /events table and the card, checked against
// schemas/dataset.schema.json, and the folder swapped into place (core/paths.h). avd-build, its
// merge, avd-augment and its merge all write through it, so a merge gives the bytes of one run.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libavd/core/progress.h"
#include "libavd/dataset/event_record.h"
#include "libavd/dataset/h5.h"

namespace avd::dataset {

class SplitAssembler {
 public:
  struct Result {
    std::filesystem::path out;
    int sequences = 0, train = 0, val = 0, test = 0, events = 0;
    int estimated_events = 0;  // not exact truth (a labeller's, docs/dataset.md)
    nlohmann::json zed_missing = nlohmann::json::array();
  };

  // Stages the split files beside `out`; `generator` is their attribute ("avd-build 0.4.0").
  SplitAssembler(const std::filesystem::path& out, const std::string& generator, int64_t total,
                 bool progress);
  ~SplitAssembler();  // an unfinished stage is removed; `out` is left as it was
  SplitAssembler(const SplitAssembler&) = delete;
  SplitAssembler& operator=(const SplitAssembler&) = delete;

  // One sequence: `meta` {"split", "attrs", "events", optional "zed_missing"}; the entry file's
  // root (datasets and attributes) becomes /sequences/<attrs.id>, then meta's attrs are set on it.
  void Add(const nlohmann::json& meta, const std::filesystem::path& entry);
  // The events tables, then `card` completed with splits, counts, sequences and zed_missing,
  // validated and written as dataset.json, and the folder swapped in.
  Result Finish(nlohmann::json card);

 private:
  struct Part {
    std::string name;
    h5::Handle file, group;
    std::vector<EventRow> rows;
    nlohmann::json counts = nlohmann::json::object();
    int sequences = 0;
  };
  std::filesystem::path out_, stage_;
  std::string tool_;
  Part parts_[3];
  nlohmann::json index_ = nlohmann::json::array();
  nlohmann::json zed_missing_ = nlohmann::json::array();
  Progress progress_;
  bool finished_ = false;
};

}  // namespace avd::dataset
