// BVH texts built inside tests: a joint list (names, parents, offsets), every joint with three
// rotation channels (Z X Y) and the root with its position too.
#pragma once

#include <array>
#include <sstream>
#include <string>
#include <vector>

namespace fusion::testing {

struct TestJoint {
  std::string name;
  int parent;  // index into the list, -1 for the root; parents come first
  std::array<double, 3> offset;
};

// frames: per frame, the root position (3) then Z X Y degrees per joint (3 each), in list order.
inline std::string bvh_text(const std::vector<TestJoint>& joints,
                            const std::vector<std::vector<double>>& frames,
                            double frame_time = 1.0 / 30) {
  std::ostringstream out;
  out << "HIERARCHY\n";
  // Depth-first with End Sites on leaves; the list order must be depth-first already (each
  // joint's parent is the previous joint or one of its ancestors).
  std::vector<int> open;
  auto close_to = [&](int parent) {
    while (!open.empty() && open.back() != parent) {
      const int j = open.back();
      bool leaf = true;
      for (const auto& k : joints)
        if (k.parent == j) leaf = false;
      if (leaf) out << "End Site\n{\nOFFSET 0 0 0\n}\n";
      out << "}\n";
      open.pop_back();
    }
  };
  for (size_t i = 0; i < joints.size(); ++i) {
    const TestJoint& j = joints[i];
    close_to(j.parent);
    out << (j.parent < 0 ? "ROOT " : "JOINT ") << j.name << "\n{\nOFFSET " << j.offset[0] << " "
        << j.offset[1] << " " << j.offset[2] << "\nCHANNELS "
        << (j.parent < 0 ? "6 Xposition Yposition Zposition " : "3 ")
        << "Zrotation Xrotation Yrotation\n";
    open.push_back(static_cast<int>(i));
  }
  close_to(-1);
  out << "MOTION\nFrames: " << frames.size() << "\nFrame Time: " << frame_time << "\n";
  for (const auto& f : frames) {
    for (size_t k = 0; k < f.size(); ++k) out << (k ? " " : "") << f[k];
    out << "\n";
  }
  return out.str();
}

}  // namespace fusion::testing
