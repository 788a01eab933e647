// What the synthetic world is made of: materials (restitution, contact duration, modal sound)
// and the objects dropped and thrown (paper §V: 24 objects of six materials; we model 12).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace avd::synth {

// One damped mode of an impact's sound: a·e^(−t/decay)·sin(2π f t).
struct Mode {
  double freq_hz;
  double decay_s;
  double amp;
};

struct MaterialSpec {
  std::string name;
  double restitution;       // vertical speed out / in
  double contact_s;         // duration of the contact force pulse (soft materials: longer)
  double loudness;          // peak level at 1 m for a 3 m/s impact of a 10 cm object
  double click;             // share of broadband contact noise in the sound
  std::vector<Mode> modes;  // for a 10 cm object; frequencies scale with 1/size
};

enum class Shape { kSphere, kBox, kCylinder };

// One solid of an object. Sphere: radius in x. Box: full extents x, y, z. Cylinder: radius in x,
// height in z (its axis). Centred at offset_m in the object's frame.
struct Part {
  Shape shape;
  Eigen::Vector3d size_m;
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();
};

struct ObjectSpec {
  std::string id;        // "wood_block"
  std::string material;  // "wood"
  // One part for the simple solids (centrally symmetric: their box centre is their centre of
  // mass whatever their orientation). Several for the lopsided ones (a mallet, a hammer, a duck):
  // real objects mostly are, and as they spin their bounding box's centre wanders about their
  // centre of mass (paper §VI-B, Table IV: centre-based timing "overlooks 3D motion"). The
  // object's origin is the parts' common centre of mass (uniform density), what it spins about.
  std::vector<Part> parts;
  cv::Vec3b color_a;  // BGR
  cv::Vec3b color_b;
  double texture_scale_m;  // size of the pattern's cells
};

const std::vector<MaterialSpec>& Materials();
const MaterialSpec& MaterialByName(const std::string& name);  // throws for an unknown name
const std::vector<ObjectSpec>& Objects();
std::vector<const ObjectSpec*> ObjectsOf(const std::string& material);
std::string ShapeName(Shape s);
// "sphere", "box", "cylinder" for one part; "compound" for several.
std::string ShapeName(const ObjectSpec& o);

// Radius of the sphere that holds the object.
double BoundingRadius(const ObjectSpec& o);
// A typical size (m) for scaling frequencies and the apparent size.
double CharacteristicSize(const ObjectSpec& o);

}  // namespace avd::synth
