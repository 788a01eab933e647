#include "libavd/synth/catalogue.h"

#include "libavd/core/error.h"

namespace avd::synth {

const std::vector<MaterialSpec>& Materials() {
  // Restitution and contact times from the usual tables for balls on hard ground; the modes
  // are rough modal fits (wood: a few hundred Hz to 2 kHz, tens of ms; metal: rings for
  // hundreds of ms; foam: dull and short). The loudness ratios follow the paper's remark that
  // wood is loud and foam soft (§VI-B).
  static const std::vector<MaterialSpec> kMaterials = {
      {"wood", 0.50, 0.35e-3, 0.60, 0.25, {{620, 0.030, 1.0}, {1350, 0.018, 0.6}, {2300, 0.010, 0.35}, {3900, 0.006, 0.2}}},
      {"metal", 0.60, 0.15e-3, 0.55, 0.15, {{1900, 0.35, 0.8}, {4200, 0.22, 0.6}, {6700, 0.15, 0.4}, {8800, 0.10, 0.25}, {11500, 0.06, 0.15}}},
      {"foam", 0.18, 3.00e-3, 0.18, 0.35, {{180, 0.012, 1.0}, {420, 0.008, 0.5}, {900, 0.004, 0.2}}},
      {"rubber", 0.80, 1.00e-3, 0.35, 0.15, {{260, 0.025, 1.0}, {610, 0.015, 0.5}, {1400, 0.008, 0.25}}},
      {"plastic", 0.60, 0.45e-3, 0.45, 0.30, {{900, 0.040, 1.0}, {2100, 0.025, 0.6}, {3600, 0.015, 0.4}, {5200, 0.009, 0.2}}},
      {"paper", 0.25, 1.50e-3, 0.28, 0.60, {{350, 0.010, 0.8}, {1100, 0.007, 0.5}, {2600, 0.004, 0.3}}},
  };
  return kMaterials;
}

const MaterialSpec& MaterialByName(const std::string& name) {
  for (const MaterialSpec& m : Materials()) {
    if (m.name == name) return m;
  }
  throw Error("synth.catalogue", StrCat("unknown material '", name,
                                        "' (known: wood, metal, foam, rubber, plastic, paper)"),
              ErrorKind::kUsage);
}

const std::vector<ObjectSpec>& Objects() {
  using V = Eigen::Vector3d;
  static const std::vector<ObjectSpec> kObjects = {
      {"wood_block", "wood", Shape::kBox, V(0.10, 0.10, 0.10), {40, 110, 190}, {20, 60, 120}, 0.025},
      {"wood_ball", "wood", Shape::kSphere, V(0.045, 0, 0), {60, 140, 210}, {30, 80, 140}, 0.02},
      {"metal_can", "metal", Shape::kCylinder, V(0.033, 0, 0.12), {200, 200, 205}, {120, 120, 130}, 0.02},
      {"steel_box", "metal", Shape::kBox, V(0.12, 0.08, 0.06), {170, 175, 180}, {90, 95, 100}, 0.02},
      {"foam_ball", "foam", Shape::kSphere, V(0.065, 0, 0), {60, 210, 240}, {30, 150, 200}, 0.03},
      {"foam_cube", "foam", Shape::kBox, V(0.14, 0.14, 0.14), {200, 120, 230}, {150, 70, 180}, 0.035},
      {"rubber_ball", "rubber", Shape::kSphere, V(0.035, 0, 0), {40, 40, 220}, {20, 20, 120}, 0.015},
      {"basketball", "rubber", Shape::kSphere, V(0.12, 0, 0), {30, 100, 230}, {10, 40, 90}, 0.04},
      {"plastic_bottle", "plastic", Shape::kCylinder, V(0.035, 0, 0.20), {230, 180, 60}, {160, 110, 30}, 0.025},
      {"plastic_box", "plastic", Shape::kBox, V(0.15, 0.10, 0.08), {80, 220, 80}, {30, 140, 30}, 0.03},
      {"paper_box", "paper", Shape::kBox, V(0.16, 0.16, 0.10), {150, 190, 220}, {100, 140, 170}, 0.04},
      {"paper_tube", "paper", Shape::kCylinder, V(0.04, 0, 0.25), {210, 230, 240}, {140, 160, 170}, 0.03},
  };
  return kObjects;
}

std::vector<const ObjectSpec*> ObjectsOf(const std::string& material) {
  std::vector<const ObjectSpec*> out;
  for (const ObjectSpec& o : Objects()) {
    if (o.material == material) out.push_back(&o);
  }
  return out;
}

std::string ShapeName(Shape s) {
  switch (s) {
    case Shape::kSphere: return "sphere";
    case Shape::kBox: return "box";
    case Shape::kCylinder: return "cylinder";
  }
  return "?";
}

double BoundingRadius(const ObjectSpec& o) {
  switch (o.shape) {
    case Shape::kSphere: return o.size_m.x();
    case Shape::kBox: return 0.5 * o.size_m.norm();
    case Shape::kCylinder: return std::sqrt(o.size_m.x() * o.size_m.x() + 0.25 * o.size_m.z() * o.size_m.z());
  }
  return 0.1;
}

double CharacteristicSize(const ObjectSpec& o) {
  switch (o.shape) {
    case Shape::kSphere: return 2 * o.size_m.x();
    case Shape::kBox: return (o.size_m.x() + o.size_m.y() + o.size_m.z()) / 3.0;
    case Shape::kCylinder: return (2 * o.size_m.x() + o.size_m.z()) / 2.0;
  }
  return 0.1;
}

}  // namespace avd::synth
