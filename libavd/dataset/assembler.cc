#include "libavd/dataset/assembler.h"

#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/log.h"
#include "libavd/core/paths.h"
#include "libavd/dataset/split.h"

namespace fs = std::filesystem;

namespace avd::dataset {
using nlohmann::json;
namespace {
constexpr const char* kComponent = "dataset.assembler";
// "avd-build" of "avd-build 0.4.0".
std::string ToolOf(const std::string& generator) {
  return generator.substr(0, generator.find(' '));
}
}  // namespace

SplitAssembler::SplitAssembler(const fs::path& out_in, const std::string& generator, int64_t total,
                               bool progress_on)
    : out_(fs::absolute(out_in).lexically_normal()),
      tool_(ToolOf(generator)),
      progress_(StrCat(tool_, ": writing"), total, progress_on && StderrIsTerminal()) {
  RemoveStaleStages(out_);
  stage_ = StagingPath(out_);
  std::error_code ec;
  fs::remove_all(stage_, ec);
  fs::create_directories(stage_);
  for (Split sp : {Split::kTrain, Split::kVal, Split::kTest}) {
    Part& part = parts_[static_cast<int>(sp)];
    part.name = SplitName(sp);
    part.file = h5::CreateFile(stage_ / (part.name + ".h5"));
    h5::SetAttr(part.file.get(), "format", std::string("avd-dataset"));
    h5::SetAttr(part.file.get(), "version", static_cast<int64_t>(1));
    h5::SetAttr(part.file.get(), "split", part.name);
    h5::SetAttr(part.file.get(), "generator", generator);
    part.group = h5::CreateGroup(part.file.get(), "sequences");
  }
}

SplitAssembler::~SplitAssembler() {
  if (!finished_) {
    for (Part& p : parts_) {
      p.group.Reset();
      p.file.Reset();
    }
    std::error_code ec;
    fs::remove_all(stage_, ec);
  }
}

void SplitAssembler::Add(const json& meta, const fs::path& entry) {
  const std::string split = meta["split"];
  Part* part = nullptr;
  for (Part& p : parts_) {
    if (p.name == split) part = &p;
  }
  const std::string id = meta["attrs"]["id"];
  {
    // HDF5 1.10 crashes inside H5Ocopy when the disk fills during the copy: look first. The
    // copy takes about the entry's size (its chunks are copied as they are compressed).
    std::error_code ec;
    const uintmax_t need = fs::file_size(entry, ec) + (uintmax_t{16} << 20);
    const fs::space_info room = fs::space(stage_, ec);
    if (!ec && room.available < need) {
      throw Error(kComponent, StrCat(out_.string(), ": no room on its disk for ", id, " (",
                                     need >> 20, " MiB needed, ", room.available >> 20,
                                     " MiB free); nothing was replaced"));
    }
    h5::Handle src = h5::OpenFile(entry);
    h5::Copy(src.get(), ".", part->group.get(), id);
  }
  h5::Handle g = h5::OpenGroup(part->group.get(), id);
  for (const auto& [k, v] : meta["attrs"].items()) h5::SetJsonAttr(g.get(), k, v);
  for (const json& e : meta["events"]) part->rows.push_back(ToRow(EventFromJson(e)));
  if (meta.contains("zed_missing")) {
    zed_missing_.push_back(meta["zed_missing"]);
    LogWarning(tool_,
               StrCat(id, ": no ZED baseline: ", meta["zed_missing"]["reason"].get<std::string>()));
  }
  const std::string mat = meta["attrs"]["material"];
  const std::string bin = meta["attrs"].value("distance_bin", "unknown");
  json& cell = part->counts[mat][bin];
  cell = cell.is_null() ? 1 : cell.get<int>() + 1;
  ++part->sequences;
  index_.push_back({{"id", id},
                    {"split", split},
                    {"session", meta["attrs"]["session"]},
                    {"clip", meta["attrs"]["clip"]},
                    {"material", mat},
                    {"object", meta["attrs"]["object"]},
                    {"range_m", meta["attrs"].value("range_m", json(nullptr))},
                    {"distance_bin", bin},
                    {"events", meta["events"].size()}});
  progress_.Advance();
}

SplitAssembler::Result SplitAssembler::Finish(json card) {
  progress_.Finish();
  Result rep;
  const h5::Handle etype = EventRowType();
  json counts = json::object(), split_info = json::object();
  for (Part& p : parts_) {
    h5::WriteSmall(p.file.get(), "events", etype.get(), {p.rows.size()}, p.rows.data());
    h5::FlushFile(p.file.get(), stage_ / (p.name + ".h5"));
    counts[p.name] = p.counts;
    split_info[p.name] = {
        {"file", p.name + ".h5"}, {"sequences", p.sequences}, {"events", p.rows.size()}};
    rep.events += static_cast<int>(p.rows.size());
    for (const EventRow& r : p.rows) rep.estimated_events += r.truth == 0;
    rep.sequences += p.sequences;
    p.group.Reset();
    p.file.Reset();
  }
  rep.train = parts_[0].sequences;
  rep.val = parts_[1].sequences;
  rep.test = parts_[2].sequences;
  card["splits"] = split_info;
  card["counts"] = counts;
  card["sequences"] = index_;
  card["zed_missing"] = zed_missing_;
  avd::json::Validate(card, avd::json::Schema("dataset"), "dataset.json (generated)");
  WriteFileAtomic(stage_ / "dataset.json", card.dump(2) + "\n");
  SwapDirectoryInto(stage_, out_);
  finished_ = true;
  rep.out = out_;
  rep.zed_missing = zed_missing_;
  return rep;
}

}  // namespace avd::dataset
