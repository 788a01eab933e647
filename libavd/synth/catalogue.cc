#include "libavd/synth/catalogue.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "libavd/core/error.h"

namespace avd::synth {

const std::vector<MaterialSpec>& Materials() {
  // Restitution and contact times from the usual tables for balls on hard ground; the modes
  // are rough modal fits (wood: a few hundred Hz to 2 kHz, tens of ms; metal: rings for
  // hundreds of ms; foam: dull and short). The loudness ratios follow the paper's remark that
  // wood is loud and foam soft (§VI-B).
  static const std::vector<MaterialSpec> kMaterials = {
      {"wood",
       0.50,
       0.35e-3,
       0.60,
       0.25,
       {{620, 0.030, 1.0}, {1350, 0.018, 0.6}, {2300, 0.010, 0.35}, {3900, 0.006, 0.2}}},
      {"metal",
       0.60,
       0.15e-3,
       0.55,
       0.15,
       {{1900, 0.35, 0.8},
        {4200, 0.22, 0.6},
        {6700, 0.15, 0.4},
        {8800, 0.10, 0.25},
        {11500, 0.06, 0.15}}},
      {"foam",
       0.18,
       3.00e-3,
       0.18,
       0.35,
       {{180, 0.012, 1.0}, {420, 0.008, 0.5}, {900, 0.004, 0.2}}},
      {"rubber",
       0.80,
       1.00e-3,
       0.35,
       0.15,
       {{260, 0.025, 1.0}, {610, 0.015, 0.5}, {1400, 0.008, 0.25}}},
      {"plastic",
       0.60,
       0.45e-3,
       0.45,
       0.30,
       {{900, 0.040, 1.0}, {2100, 0.025, 0.6}, {3600, 0.015, 0.4}, {5200, 0.009, 0.2}}},
      {"paper",
       0.25,
       1.50e-3,
       0.28,
       0.60,
       {{350, 0.010, 0.8}, {1100, 0.007, 0.5}, {2600, 0.004, 0.3}}},
  };
  return kMaterials;
}

const MaterialSpec& MaterialByName(const std::string& name) {
  for (const MaterialSpec& m : Materials()) {
    if (m.name == name) return m;
  }
  throw Error(
      "synth.catalogue",
      StrCat("unknown material '", name, "' (known: wood, metal, foam, rubber, plastic, paper)"),
      ErrorKind::kUsage);
}

namespace {

double Volume(const Part& p) {
  switch (p.shape) {
    case Shape::kSphere:
      return 4.0 / 3.0 * std::numbers::pi * std::pow(p.size_m.x(), 3);
    case Shape::kBox:
      return p.size_m.prod();
    case Shape::kCylinder:
      return std::numbers::pi * p.size_m.x() * p.size_m.x() * p.size_m.z();
  }
  return 0;
}

double PartRadius(const Part& p) {
  switch (p.shape) {
    case Shape::kSphere:
      return p.size_m.x();
    case Shape::kBox:
      return 0.5 * p.size_m.norm();
    case Shape::kCylinder:
      return std::sqrt(p.size_m.x() * p.size_m.x() + 0.25 * p.size_m.z() * p.size_m.z());
  }
  return 0.1;
}

// Half extents of a part's axis-aligned box in the object's frame.
Eigen::Vector3d HalfExtents(const Part& p) {
  switch (p.shape) {
    case Shape::kSphere:
      return Eigen::Vector3d::Constant(p.size_m.x());
    case Shape::kBox:
      return 0.5 * p.size_m;
    case Shape::kCylinder:
      return Eigen::Vector3d(p.size_m.x(), p.size_m.x(), 0.5 * p.size_m.z());
  }
  return Eigen::Vector3d::Zero();
}

// Moves the parts so that their common centre of mass (uniform density) is the origin.
ObjectSpec AboutCentreOfMass(ObjectSpec o) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  double mass = 0;
  for (const Part& p : o.parts) {
    c += Volume(p) * p.offset_m;
    mass += Volume(p);
  }
  c /= mass;
  for (Part& p : o.parts) p.offset_m -= c;
  return o;
}

}  // namespace

const std::vector<ObjectSpec>& Objects() {
  using V = Eigen::Vector3d;
  using enum Shape;
  static const std::vector<ObjectSpec> kObjects = {
      {"wood_block", "wood", {{kBox, V(0.10, 0.10, 0.10)}}, {40, 110, 190}, {20, 60, 120}, 0.025},
      {"wood_ball", "wood", {{kSphere, V(0.045, 0, 0)}}, {60, 140, 210}, {30, 80, 140}, 0.02},
      {"metal_can",
       "metal",
       {{kCylinder, V(0.033, 0, 0.12)}},
       {200, 200, 205},
       {120, 120, 130},
       0.02},
      {"steel_box", "metal", {{kBox, V(0.12, 0.08, 0.06)}}, {170, 175, 180}, {90, 95, 100}, 0.02},
      {"foam_ball", "foam", {{kSphere, V(0.065, 0, 0)}}, {60, 210, 240}, {30, 150, 200}, 0.03},
      {"foam_cube", "foam", {{kBox, V(0.14, 0.14, 0.14)}}, {200, 120, 230}, {150, 70, 180}, 0.035},
      {"rubber_ball", "rubber", {{kSphere, V(0.035, 0, 0)}}, {40, 40, 220}, {20, 20, 120}, 0.015},
      {"basketball", "rubber", {{kSphere, V(0.12, 0, 0)}}, {30, 100, 230}, {10, 40, 90}, 0.04},
      {"plastic_bottle",
       "plastic",
       {{kCylinder, V(0.035, 0, 0.20)}},
       {230, 180, 60},
       {160, 110, 30},
       0.025},
      {"plastic_box", "plastic", {{kBox, V(0.15, 0.10, 0.08)}}, {80, 220, 80}, {30, 140, 30}, 0.03},
      {"paper_box", "paper", {{kBox, V(0.16, 0.16, 0.10)}}, {150, 190, 220}, {100, 140, 170}, 0.04},
      {"paper_tube",
       "paper",
       {{kCylinder, V(0.04, 0, 0.25)}},
       {210, 230, 240},
       {140, 160, 170},
       0.03},
      // Lopsided objects, one per material: what spins about a centre of mass its box does not
      // share.
      AboutCentreOfMass(
          {"wood_mallet",
           "wood",
           {{kBox, V(0.20, 0.025, 0.025)}, {kBox, V(0.05, 0.06, 0.08), V(0.11, 0, 0)}},
           {50, 120, 170},
           {25, 70, 110},
           0.02}),
      AboutCentreOfMass(
          {"metal_hammer",
           "metal",
           {{kCylinder, V(0.012, 0, 0.22)}, {kBox, V(0.11, 0.025, 0.03), V(0, 0, 0.125)}},
           {185, 185, 190},
           {70, 75, 85},
           0.015}),
      AboutCentreOfMass(
          {"foam_l_block",
           "foam",
           {{kBox, V(0.15, 0.06, 0.05)}, {kBox, V(0.05, 0.06, 0.10), V(-0.05, 0, 0.075)}},
           {90, 200, 240},
           {40, 140, 200},
           0.03}),
      AboutCentreOfMass({"rubber_duck",
                         "rubber",
                         {{kSphere, V(0.045, 0, 0)},
                          {kSphere, V(0.028, 0, 0), V(0.03, 0, 0.06)},
                          {kBox, V(0.03, 0.02, 0.012), V(0.065, 0, 0.058)}},
                         {30, 210, 240},
                         {20, 120, 230},
                         0.02}),
      AboutCentreOfMass({"plastic_spray_bottle",
                         "plastic",
                         {{kCylinder, V(0.035, 0, 0.16)},
                          {kCylinder, V(0.013, 0, 0.05), V(0, 0, 0.105)},
                          {kBox, V(0.05, 0.02, 0.03), V(0.025, 0, 0.14)}},
                         {210, 120, 60},
                         {140, 60, 20},
                         0.025}),
      AboutCentreOfMass(
          {"paper_folder",
           "paper",
           {{kBox, V(0.22, 0.16, 0.008)}, {kBox, V(0.008, 0.16, 0.12), V(0.106, 0, 0.064)}},
           {120, 200, 230},
           {70, 140, 180},
           0.04}),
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
    case Shape::kSphere:
      return "sphere";
    case Shape::kBox:
      return "box";
    case Shape::kCylinder:
      return "cylinder";
  }
  return "?";
}

std::string ShapeName(const ObjectSpec& o) {
  return o.parts.size() == 1 ? ShapeName(o.parts[0].shape) : "compound";
}

double BoundingRadius(const ObjectSpec& o) {
  double r = 0;
  for (const Part& p : o.parts) r = std::max(r, p.offset_m.norm() + PartRadius(p));
  return r;
}

double CharacteristicSize(const ObjectSpec& o) {
  if (o.parts.size() == 1) {
    const Part& p = o.parts[0];
    switch (p.shape) {
      case Shape::kSphere:
        return 2 * p.size_m.x();
      case Shape::kBox:
        return (p.size_m.x() + p.size_m.y() + p.size_m.z()) / 3.0;
      case Shape::kCylinder:
        return (2 * p.size_m.x() + p.size_m.z()) / 2.0;
    }
  }
  // Several parts: the mean extent of the box that holds them, in the object's frame.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
  for (const Part& p : o.parts) {
    lo = lo.cwiseMin(p.offset_m - HalfExtents(p));
    hi = hi.cwiseMax(p.offset_m + HalfExtents(p));
  }
  return (hi - lo).sum() / 3.0;
}

}  // namespace avd::synth
