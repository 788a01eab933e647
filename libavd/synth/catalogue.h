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
  double restitution;    // vertical speed out / in
  double contact_s;      // duration of the contact force pulse (soft materials: longer)
  double loudness;       // peak level at 1 m for a 3 m/s impact of a 10 cm object
  double click;          // share of broadband contact noise in the sound
  std::vector<Mode> modes;  // for a 10 cm object; frequencies scale with 1/size
};

enum class Shape { kSphere, kBox, kCylinder };

struct ObjectSpec {
  std::string id;        // "wood_block"
  std::string material;  // "wood"
  Shape shape;
  // Sphere: radius in x. Box: full extents x, y, z. Cylinder: radius in x, height in z.
  Eigen::Vector3d size_m;
  cv::Vec3b color_a;  // BGR
  cv::Vec3b color_b;
  double texture_scale_m;  // size of the pattern's cells
};

const std::vector<MaterialSpec>& Materials();
const MaterialSpec& MaterialByName(const std::string& name);  // throws for an unknown name
const std::vector<ObjectSpec>& Objects();
std::vector<const ObjectSpec*> ObjectsOf(const std::string& material);
std::string ShapeName(Shape s);

// Radius of the sphere that holds the object.
double BoundingRadius(const ObjectSpec& o);
// A typical size (m) for scaling frequencies and the apparent size.
double CharacteristicSize(const ObjectSpec& o);

}  // namespace avd::synth
