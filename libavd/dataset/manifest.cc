#include "libavd/dataset/manifest.h"

#include <algorithm>
#include <optional>
#include <set>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/json.h"
#include "libavd/core/paths.h"

namespace fs = std::filesystem;

namespace avd::dataset {
using nlohmann::json;
namespace {
constexpr const char* kComponent = "dataset.manifest";

Eigen::Vector3d Vec3(const json& j) {
  return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
}

Extrinsic ParseExtrinsic(const json& j) {
  Extrinsic e;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c)
      e.rotation(r, c) =
          j["rotation"][static_cast<size_t>(r)][static_cast<size_t>(c)].get<double>();
  }
  e.translation_m = Vec3(j["translation_m"]);
  return e;
}

Intrinsics ParseCamera(const json& j) {
  Intrinsics k;
  k.fx = j["fx_px"];
  k.fy = j["fy_px"];
  k.cx = j["cx_px"];
  k.cy = j["cy_px"];
  k.width = j.value("width", 0);
  k.height = j.value("height", 0);
  return k;
}

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + v[i];
  return s;
}
}  // namespace

const std::vector<std::string>& DefaultMaterials() {
  static const std::vector<std::string> k = {"wood", "metal", "foam", "rubber", "plastic", "paper"};
  return k;
}

namespace {
// Every problem of a manifest, gathered so that one error lists them all (a user fixes them in
// one pass), with the JSON path of each.
struct Problems {
  fs::path dir;
  std::vector<std::string> list;
  void Add(const std::string& path, const std::string& why) { list.push_back(path + ": " + why); }
  // `rel` inside the session folder, or a problem.
  std::optional<fs::path> Resolve(const std::string& rel, const std::string& what) {
    try {
      return ResolveInside(dir, rel, what);
    } catch (const Error& e) {
      list.push_back(e.message());
      return std::nullopt;
    }
  }
};

std::vector<AnchorSpec> ParseAnchors(const json& m, Problems* pr, std::set<std::string>* ids) {
  std::vector<AnchorSpec> anchors;
  if (!m.contains("anchors")) return anchors;
  for (size_t i = 0; i < m["anchors"].size(); ++i) {
    const json& a = m["anchors"][i];
    const std::string where = StrCat("anchors/", i);
    AnchorSpec spec;
    spec.id = a["id"];
    if (!ids->insert(spec.id).second)
      pr->Add(where + "/id", StrCat("'", spec.id, "' is used twice"));
    if (a.contains("lidar")) spec.lidar = pr->Resolve(a["lidar"], where + "/lidar");
    if (a.contains("marker_hint_m")) spec.hint_m = Vec3(a["marker_hint_m"]);
    if (a.contains("position_m")) spec.position_m = Vec3(a["position_m"]);
    if (a.contains("contact_offset_m")) spec.contact_offset_m = Vec3(a["contact_offset_m"]);
    if (a.contains("marker") && a["marker"].contains("min_reflectivity"))
      spec.min_reflectivity = a["marker"]["min_reflectivity"];
    if (!spec.position_m && !(spec.lidar && spec.hint_m)) {
      pr->Add(where, "needs position_m, or lidar and marker_hint_m to find its marker");
    }
    anchors.push_back(spec);
  }
  return anchors;
}

// A material and an anchor the session knows, or a problem at `where`.
void CheckMaterialAndAnchor(const std::string& where, const std::string& material,
                            const std::string& anchor, const Session& s,
                            const std::set<std::string>& anchor_ids, Problems* pr) {
  if (std::find(s.materials.begin(), s.materials.end(), material) == s.materials.end())
    pr->Add(where + "/material", StrCat("'", material, "' is not one of ", Join(s.materials)));
  if (!anchor_ids.count(anchor)) {
    pr->Add(
        where + "/anchor",
        StrCat("'", anchor, "' is not an anchor of this session (",
               anchor_ids.empty() ? "none listed" : Join({anchor_ids.begin(), anchor_ids.end()}),
               ")"));
  }
}

// A long recording's takes: unique ids, windows in order and apart, what each threw and where.
std::vector<TakeSpec> ParseTakes(const json& c, const std::string& where, const ClipSpec& clip,
                                 const Session& s, const std::set<std::string>& anchor_ids,
                                 Problems* pr) {
  std::vector<TakeSpec> takes;
  std::set<std::string> ids;
  for (size_t k = 0; k < c["takes"].size(); ++k) {
    const json& t = c["takes"][k];
    const std::string at = StrCat(where, "/takes/", k);
    TakeSpec spec;
    spec.id = t["id"];
    if (!ids.insert(spec.id).second) pr->Add(at + "/id", StrCat("'", spec.id, "' is used twice"));
    spec.t_from_s = t["t_from_s"];
    spec.t_to_s = t["t_to_s"];
    if (spec.t_to_s < spec.t_from_s)
      pr->Add(at + "/t_to_s", StrCat(spec.t_to_s, " s is before t_from_s ", spec.t_from_s, " s"));
    if (!takes.empty() && spec.t_from_s <= takes.back().t_to_s) {
      pr->Add(at + "/t_from_s",
              StrCat(spec.t_from_s, " s is not after the previous take's t_to_s ",
                     takes.back().t_to_s, " s: takes are in order and do not overlap"));
    }
    spec.object = t.value("object", clip.object);
    spec.material = t.value("material", clip.material);
    spec.anchor = t.value("anchor", clip.anchor);
    CheckMaterialAndAnchor(at, spec.material, spec.anchor, s, anchor_ids, pr);
    // The clip's pixel is its own anchor's: another anchor's take has none unless it says.
    if (t.contains("anchor_pixel"))
      spec.anchor_pixel = Eigen::Vector2d(t["anchor_pixel"][0], t["anchor_pixel"][1]);
    else if (spec.anchor == clip.anchor)
      spec.anchor_pixel = clip.anchor_pixel;
    takes.push_back(spec);
  }
  return takes;
}

// Clip i of the manifest `m`: its file, object, material and anchor (checked against the
// session's), device, camera and ZED baseline.
ClipSpec ParseClip(const json& m, size_t i, const Session& s,
                   const std::set<std::string>& anchor_ids, std::set<std::string>* clip_ids,
                   Problems* pr) {
  const json& c = m["clips"][i];
  const std::string where = StrCat("clips/", i);
  ClipSpec spec;
  spec.index = static_cast<int>(i);
  spec.id = c["id"];
  if (!clip_ids->insert(spec.id).second)
    pr->Add(where + "/id", StrCat("'", spec.id, "' is used twice"));
  spec.path_rel = c["path"];
  if (auto p = pr->Resolve(spec.path_rel, where + "/path")) spec.path = *p;
  spec.object = c["object"];
  spec.material = c["material"];
  spec.anchor = c["anchor"];
  CheckMaterialAndAnchor(where, spec.material, spec.anchor, s, anchor_ids, pr);
  spec.temperature_c = c.value("temperature_c", m.value("temperature_c", 20.0));
  const json dev = c.value("device", m.value("device", json::object()));
  spec.device_make = dev.value("make", "");
  spec.device_model = dev.value("model", "");
  if (c.contains("camera")) spec.camera = ParseCamera(c["camera"]);
  if (c.contains("anchor_pixel"))
    spec.anchor_pixel = Eigen::Vector2d(c["anchor_pixel"][0], c["anchor_pixel"][1]);
  if (c.contains("lidar_to_camera")) spec.lidar_to_camera = ParseExtrinsic(c["lidar_to_camera"]);
  if (c.contains("zed")) {
    spec.zed_depth_rel = c["zed"]["depth"];
    spec.zed_depth = pr->Resolve(spec.zed_depth_rel, where + "/zed/depth");
    if (c["zed"].contains("pixel"))
      spec.zed_pixel = Eigen::Vector2d(c["zed"]["pixel"][0], c["zed"]["pixel"][1]);
    spec.zed_pfm_unit_m = c["zed"].value("pfm_unit_m", 1.0);
  }
  if (c.contains("takes")) spec.takes = ParseTakes(c, where, spec, s, anchor_ids, pr);
  return spec;
}

// session.json read, hashed and validated against its schema.
void ReadManifest(const fs::path& dir_in, Session* s) {
  const fs::path manifest_path = s->dir / "session.json";
  std::error_code ec;
  if (!fs::exists(manifest_path, ec)) {
    throw Error(kComponent,
                StrCat(dir_in.string(),
                       ": no session.json (the manifest, see schemas/session.schema.json)"));
  }
  const std::string text = ReadFile(manifest_path);
  s->manifest_sha256 = Sha256Hex(text);
  s->manifest = avd::json::Parse(text, manifest_path.string());
  avd::json::Validate(s->manifest, avd::json::Schema("session"), manifest_path.string());
}
}  // namespace

Session LoadSession(const fs::path& dir_in) {
  Session s;
  std::error_code ec;
  if (!fs::is_directory(dir_in, ec))
    throw Error(kComponent, StrCat(dir_in.string(), ": not a session folder"));
  s.dir = fs::weakly_canonical(fs::absolute(dir_in));
  ReadManifest(dir_in, &s);
  const json& m = s.manifest;
  s.name = m.value("name", s.dir.filename().string());
  s.materials =
      m.contains("materials") ? m["materials"].get<std::vector<std::string>>() : DefaultMaterials();
  if (m.contains("rig")) {
    if (m["rig"].contains("lidar_to_camera"))
      s.lidar_to_camera = ParseExtrinsic(m["rig"]["lidar_to_camera"]);
    if (m["rig"].contains("lidar_to_zed"))
      s.lidar_to_zed = ParseExtrinsic(m["rig"]["lidar_to_zed"]);
  }
  Problems pr{s.dir, {}};
  std::set<std::string> anchor_ids;
  s.anchors = ParseAnchors(m, &pr, &anchor_ids);
  std::set<std::string> clip_ids;
  for (size_t i = 0; i < m["clips"].size(); ++i) {
    s.clips.push_back(ParseClip(m, i, s, anchor_ids, &clip_ids, &pr));
  }
  if (m.contains("truth")) {
    if (auto p = pr.Resolve(m["truth"], "truth")) {
      const std::string t = ReadFile(*p);
      s.truth_sha256 = Sha256Hex(t);
      s.truth = avd::json::Parse(t, p->string());
      avd::json::Validate(*s.truth, avd::json::Schema("truth"), p->string());
      s.truth_path = *p;
    }
  }
  if (!pr.list.empty()) {
    std::string msg =
        StrCat((s.dir / "session.json").string(), ": ", pr.list.size(), " problem(s):");
    for (const std::string& p : pr.list) msg += "\n  " + p;
    throw Error(kComponent, msg);
  }
  return s;
}

nlohmann::json LoadMasks(const std::filesystem::path& path) {
  nlohmann::json m = avd::json::LoadValidated(path, "masks");
  const nlohmann::json& frames = m["frames"];
  for (size_t i = 0; i < frames.size(); ++i) {
    if (!frames[i].contains("rle")) continue;
    const nlohmann::json& rle = frames[i]["rle"];
    // Bounded by the schema (16384 a side, runs up to 2^28): neither sum nor product overflows.
    const int64_t h = rle["size"][0], w = rle["size"][1];
    int64_t sum = 0;
    for (const nlohmann::json& c : rle["counts"]) {
      sum += c.get<int64_t>();
      if (sum > h * w) break;
    }
    if (sum != h * w) {
      throw Error(kComponent, StrCat(path.string(), ": frames/", i, "/rle/counts: the runs cover ",
                                     sum >= h * w ? "more than " : "", sum,
                                     " pixels but rle/size is ", h, "x", w));
    }
  }
  return m;
}

std::string DeviceOf(const nlohmann::json& at) {
  const std::string make = at.value("device_make", ""), model = at.value("device_model", "");
  return make.empty() && model.empty() ? std::string() : make + " " + model;
}

}  // namespace avd::dataset
