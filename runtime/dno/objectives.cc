#include "dno/objectives.h"

#include <ATen/ATen.h>

#include "body/skeleton.h"

namespace fusion::dno {
namespace {

using namespace body;

at::Tensor contact_joints(const at::Tensor& like) {
  return at::tensor(std::vector<int64_t>(kContactJoints.begin(), kContactJoints.end()),
                    like.options().dtype(at::kLong));
}

// Predicted contacts (B, N, 4) in [0, 1].
at::Tensor predicted_contact(const Evaluation& e) {
  return e.features.slice(-1, motion::kContacts, motion::kContacts + 4).clamp(0, 1);
}

class Likelihood : public Objective {
 public:
  std::string name() const override { return kLikelihood; }
  at::Tensor loss(const Evaluation& e) const override { return e.z.pow(2).mean(); }
};

class Decorrelation : public Objective {
 public:
  std::string name() const override { return kDecorrelation; }
  at::Tensor loss(const Evaluation& e) const override {
    at::Tensor z = e.z.transpose(1, 2);  // (B, D, N)
    at::Tensor sum = at::zeros({}, z.options());
    while (z.size(-1) >= 8) {
      const at::Tensor lag = (z.slice(-1, 1) * z.slice(-1, 0, -1)).mean(-1);  // (B, D)
      sum = sum + lag.pow(2).mean();
      z = at::avg_pool1d(z, 2);
    }
    return sum;
  }
};

class FootSkating : public Objective {
 public:
  std::string name() const override { return kFoot; }
  at::Tensor loss(const Evaluation& e) const override {
    const at::Tensor p = e.decoded.fk.positions.index_select(-2, contact_joints(e.z));
    const at::Tensor v = p.slice(-3, 1) - p.slice(-3, 0, -1);
    return (v.pow(2).sum(-1) * predicted_contact(e).slice(-2, 0, -1)).mean();
  }
};

class FootHeight : public Objective {
 public:
  explicit FootHeight(double floor) : floor_(floor) {}
  std::string name() const override { return kFootHeight; }
  at::Tensor loss(const Evaluation& e) const override {
    const at::Tensor h =
        e.decoded.fk.positions.index_select(-2, contact_joints(e.z)).select(-1, 1) - floor_;
    return ((h - 0.08).clamp_min(0).pow(2) * predicted_contact(e)).mean();
  }

 private:
  double floor_;
};

class Smoothness : public Objective {
 public:
  std::string name() const override { return kSmoothness; }
  at::Tensor loss(const Evaluation& e) const override {
    const at::Tensor p = e.decoded.fk.positions.slice(-2, 0, kNumJoints);  // (B, N, 55, 3)
    if (p.size(-3) < 4) return at::zeros({}, p.options());
    const at::Tensor jerk =
        p.slice(-3, 3) - 3 * p.slice(-3, 2, -1) + 3 * p.slice(-3, 1, -2) - p.slice(-3, 0, -3);
    return jerk.pow(2).sum(-1).mean();
  }
};

class Close : public Objective {
 public:
  Close(std::vector<Point> points, at::Tensor targets, at::Tensor mask)
      : points_(std::move(points)), targets_(std::move(targets)), mask_(std::move(mask)) {
    for (const Point& p : points_) sites_ = sites_ || p.kind == Point::kSite;
  }
  std::string name() const override { return kClose; }
  bool needs_sites() const override { return sites_; }
  at::Tensor loss(const Evaluation& e) const override {
    std::vector<at::Tensor> columns;
    for (const Point& p : points_) {
      const at::Tensor& source = p.kind == Point::kSite ? e.sites : e.decoded.fk.positions;
      columns.push_back(source.select(-2, p.index));
    }
    const at::Tensor positions = at::stack(columns, -2);  // (B, N, P, 3)
    const at::Tensor mask = mask_.to(positions.dtype());
    const at::Tensor l1 = (positions - targets_.to(positions.dtype())).abs().sum(-1) * mask;
    return l1.sum() / mask.sum().clamp_min(1);
  }

 private:
  std::vector<Point> points_;
  at::Tensor targets_, mask_;
  bool sites_ = false;
};

class Orientation : public Objective {
 public:
  Orientation(std::vector<int> keypoints, at::Tensor targets, at::Tensor mask)
      : index_(at::tensor(std::vector<int64_t>(keypoints.begin(), keypoints.end()))),
        targets_(std::move(targets)),
        mask_(std::move(mask)) {}
  std::string name() const override { return kOrientation; }
  at::Tensor loss(const Evaluation& e) const override {
    const at::Tensor r = e.decoded.fk.rotations.index_select(-3, index_);  // (B, N, P, 3, 3)
    const at::Tensor mask = mask_.to(r.dtype());
    const at::Tensor d = (r - targets_.to(r.dtype())).pow(2).sum({-1, -2}) * mask;
    return d.sum() / mask.sum().clamp_min(1);
  }

 private:
  at::Tensor index_, targets_, mask_;
};

class Contact : public Objective {
 public:
  explicit Contact(std::vector<ContactPair> pairs) : pairs_(std::move(pairs)) {}
  std::string name() const override { return kContact; }
  bool needs_sites() const override { return true; }
  at::Tensor loss(const Evaluation& e) const override {
    at::Tensor sum = at::zeros({}, e.sites.options());
    for (const ContactPair& c : pairs_) {
      const at::Tensor frame = c.window >= 0 ? e.sites[c.window][c.frame].unsqueeze(0)
                                             : e.sites.select(1, c.frame);  // (B, S, 3)
      sum = sum + (frame.select(-2, c.a) - frame.select(-2, c.b)).norm(2, -1).mean();
    }
    return sum / static_cast<double>(std::max<size_t>(1, pairs_.size()));
  }

 private:
  std::vector<ContactPair> pairs_;
};

class Penetration : public Objective {
 public:
  explicit Penetration(const BodyModel& model) {
    // Every keypoint against every capsule that touches neither it nor its parent or children.
    const auto& parents = keypoint_parents();
    std::vector<int64_t> points, a, b;
    std::vector<float> radius;
    for (const Capsule& c : model.capsules()) {
      for (int k = 0; k < kNumKeypoints; ++k) {
        auto near = [&](int j) {
          return j == k || parents[j] == k ||
                 (parents[k] >= 0 && (j == parents[k] || parents[parents[k]] == j));
        };
        if (near(c.a) || near(c.b)) continue;
        points.push_back(k);
        a.push_back(c.a);
        b.push_back(c.b);
        radius.push_back(c.radius_m);
      }
    }
    points_ = at::tensor(points);
    a_ = at::tensor(a);
    b_ = at::tensor(b);
    radius_ = at::tensor(radius);
  }
  std::string name() const override { return kPenetration; }
  at::Tensor loss(const Evaluation& e) const override {
    const at::Tensor& p = e.decoded.fk.positions;
    const at::Tensor x = p.index_select(-2, points_), a = p.index_select(-2, a_),
                     b = p.index_select(-2, b_);
    const at::Tensor ab = b - a;
    const at::Tensor t =
        (((x - a) * ab).sum(-1) / ab.pow(2).sum(-1).clamp_min(1e-12)).clamp(0, 1).unsqueeze(-1);
    const at::Tensor d = (x - (a + t * ab)).norm(2, -1);
    return (radius_.to(d.dtype()) - d).clamp_min(0).pow(2).mean();
  }

 private:
  at::Tensor points_, a_, b_, radius_;
};

}  // namespace

std::shared_ptr<const Objective> likelihood() { return std::make_shared<Likelihood>(); }
std::shared_ptr<const Objective> decorrelation() { return std::make_shared<Decorrelation>(); }
std::shared_ptr<const Objective> foot_skating() { return std::make_shared<FootSkating>(); }
std::shared_ptr<const Objective> foot_height(double floor) {
  return std::make_shared<FootHeight>(floor);
}
std::shared_ptr<const Objective> smoothness() { return std::make_shared<Smoothness>(); }
std::shared_ptr<const Objective> close(std::vector<Point> points, at::Tensor targets,
                                       at::Tensor mask) {
  return std::make_shared<Close>(std::move(points), std::move(targets), std::move(mask));
}
std::shared_ptr<const Objective> orientation(std::vector<int> keypoints, at::Tensor targets,
                                             at::Tensor mask) {
  return std::make_shared<Orientation>(std::move(keypoints), std::move(targets), std::move(mask));
}
std::shared_ptr<const Objective> contact(std::vector<ContactPair> pairs) {
  return std::make_shared<Contact>(std::move(pairs));
}
std::shared_ptr<const Objective> penetration(const BodyModel& model) {
  return std::make_shared<Penetration>(model);
}

}  // namespace fusion::dno
