// RNEA over many samples of a tree of revolute joints, several samples at once: one per lane of
// a SIMD register. Every sample of a batch goes through the same arithmetic (one model), so the
// samples are the natural vector dimension; Pinocchio's rnea runs one sample at a time through
// its joint visitors, about 2 us a sample for the hand here, a third of which this removes
// before the lanes multiply it.
//
// The recursion is Pinocchio's (pinocchio/src/algorithm/rnea.hxx): local frames, motion vectors
// (linear, angular), a_0 = -gravity, f_i = I_i a_i + v_i x* (I_i v_i), tau_i = S_i^T f_i, forces
// passed to the parent through liMi. It is used only for models whose every joint is a revolute
// one (RX, RY, RZ or unaligned); RevoluteTree::supported says so, and the Engine keeps
// Pinocchio's rnea for the others.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include "pinocchio/multibody.hpp"

namespace lanes {

constexpr int kWidth = 8;  // 8 doubles: one AVX-512 register, two AVX2 ones
typedef double Pack __attribute__((vector_size(kWidth * sizeof(double))));

struct V3 {
  Pack x, y, z;
};

inline V3 operator+(const V3& a, const V3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(const V3& a, const V3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(const V3& a, const Pack& s) { return {a.x * s, a.y * s, a.z * s}; }
inline V3 operator*(const V3& a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline Pack dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(const V3& a, const V3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
// The cross product with a constant vector c (c x a).
inline V3 cross(const Eigen::Vector3d& c, const V3& a) {
  return {c.y() * a.z - c.z() * a.y, c.z() * a.x - c.x() * a.z, c.x() * a.y - c.y() * a.x};
}
inline V3 constant(const Eigen::Vector3d& c) {
  const Pack zero = {};
  return {zero + c.x(), zero + c.y(), zero + c.z()};
}
inline V3 times(const Eigen::Matrix3d& m, const V3& a) {
  return {m(0, 0) * a.x + m(0, 1) * a.y + m(0, 2) * a.z, m(1, 0) * a.x + m(1, 1) * a.y + m(1, 2) * a.z,
          m(2, 0) * a.x + m(2, 1) * a.y + m(2, 2) * a.z};
}
inline V3 transposed_times(const Eigen::Matrix3d& m, const V3& a) {
  return {m(0, 0) * a.x + m(1, 0) * a.y + m(2, 0) * a.z, m(0, 1) * a.x + m(1, 1) * a.y + m(2, 1) * a.z,
          m(0, 2) * a.x + m(1, 2) * a.y + m(2, 2) * a.z};
}
// The rotation by the angle (cos c, sin s) about the unit axis u, applied to a (Rodrigues).
inline V3 turned(const Eigen::Vector3d& u, const Pack& c, const Pack& s, const V3& a) {
  const V3 uxa = cross(u, a);
  const Pack along = (1.0 - c) * (u.x() * a.x + u.y() * a.y + u.z() * a.z);
  return {a.x * c + uxa.x * s + along * u.x(), a.y * c + uxa.y * s + along * u.y(),
          a.z * c + uxa.z * s + along * u.z()};
}

}  // namespace lanes

// The model's numbers that the recursion needs, read once from a pinocchio::Model.
struct RevoluteTree {
  bool supported = false;
  std::vector<int> parent, column;  // per joint 1..n: its parent joint (0: the base), its index in v
  std::vector<Eigen::Matrix3d> rotation, inertia;  // the joint placement's rotation; the inertia at the COM
  std::vector<Eigen::Vector3d> translation, axis, com;
  std::vector<double> mass;
  Eigen::Vector3d gravity = Eigen::Vector3d::Zero();

  explicit RevoluteTree(const pinocchio::Model& model) {
    const size_t n = static_cast<size_t>(model.njoints);
    parent.assign(n, 0);
    column.assign(n, 0);
    rotation.assign(n, Eigen::Matrix3d::Identity());
    inertia.assign(n, Eigen::Matrix3d::Zero());
    translation.assign(n, Eigen::Vector3d::Zero());
    axis.assign(n, Eigen::Vector3d::Zero());
    com.assign(n, Eigen::Vector3d::Zero());
    mass.assign(n, 0.0);
    for (size_t i = 1; i < n; ++i) {
      const auto& joint = model.joints[i].toVariant();
      if (boost::get<pinocchio::JointModelRX>(&joint)) {
        axis[i] = Eigen::Vector3d::UnitX();
      } else if (boost::get<pinocchio::JointModelRY>(&joint)) {
        axis[i] = Eigen::Vector3d::UnitY();
      } else if (boost::get<pinocchio::JointModelRZ>(&joint)) {
        axis[i] = Eigen::Vector3d::UnitZ();
      } else if (const auto* unaligned = boost::get<pinocchio::JointModelRevoluteUnaligned>(&joint)) {
        axis[i] = unaligned->axis;
      } else {
        return;  // another kind of joint: Pinocchio's rnea
      }
      parent[i] = static_cast<int>(model.parents[i]);
      column[i] = model.joints[i].idx_v();
      rotation[i] = model.jointPlacements[i].rotation();
      translation[i] = model.jointPlacements[i].translation();
      mass[i] = model.inertias[i].mass();
      com[i] = model.inertias[i].lever();
      inertia[i] = model.inertias[i].inertia().matrix();
    }
    gravity = model.gravity.linear();
    supported = n > 1;
  }

  // tau (N, nv) for q, v, a (N, nv), row-major, samples [begin, end).
  void rnea(const double* q, const double* v, const double* a, double* tau, size_t nv, size_t begin,
            size_t end) const {
    using lanes::Pack;
    using lanes::V3;
    constexpr size_t W = lanes::kWidth;
    const size_t n = parent.size();
    std::vector<V3> lin(n), ang(n), acc_lin(n), acc_ang(n), f_lin(n), f_ang(n);
    std::vector<Pack> cosine(n), sine(n);
    for (size_t start = begin; start < end; start += W) {
      const size_t lanes_used = std::min(W, end - start);
      auto gather = [&](const double* x, int col) {
        Pack p = {};
        for (size_t l = 0; l < lanes_used; ++l) p[l] = x[(start + l) * nv + col];
        return p;
      };
      const Pack zero = {};
      lin[0] = ang[0] = acc_ang[0] = {zero, zero, zero};
      acc_lin[0] = lanes::constant(-gravity);
      for (size_t i = 1; i < n; ++i) {
        const Pack qi = gather(q, column[i]), vi = gather(v, column[i]), ai = gather(a, column[i]);
        for (size_t l = 0; l < W; ++l) {
          cosine[i][l] = std::cos(qi[l]);
          sine[i][l] = std::sin(qi[l]);
        }
        const Pack c = cosine[i], minus_s = -sine[i];
        const Eigen::Vector3d& u = axis[i];
        const Eigen::Vector3d& p = translation[i];
        const Eigen::Matrix3d& r = rotation[i];
        const int up = parent[i];
        // liMi.actInv: into joint i's frame (liMi = placement * rotation about u by q).
        const V3 w = lanes::turned(u, c, minus_s, lanes::transposed_times(r, ang[up]));
        const V3 vl = lanes::turned(u, c, minus_s, lanes::transposed_times(r, lin[up] - lanes::cross(p, ang[up])));
        const V3 aw = lanes::turned(u, c, minus_s, lanes::transposed_times(r, acc_ang[up]));
        const V3 al = lanes::turned(u, c, minus_s, lanes::transposed_times(r, acc_lin[up] - lanes::cross(p, acc_ang[up])));
        const V3 joint_rate = lanes::constant(u) * vi;  // S qdot, angular
        ang[i] = w + joint_rate;
        lin[i] = vl;
        // a_i = X a_parent + S qddot + v_i x (S qdot)
        acc_ang[i] = aw + lanes::constant(u) * ai + lanes::cross(ang[i], joint_rate);
        acc_lin[i] = al + lanes::cross(lin[i], joint_rate);
        // f_i = I a_i + v_i x* (I v_i)
        const double m = mass[i];
        const Eigen::Vector3d& cm = com[i];
        const Eigen::Matrix3d& inertia_i = inertia[i];
        const V3 h_lin = (lin[i] - lanes::cross(cm, ang[i])) * m;
        const V3 h_ang = lanes::times(inertia_i, ang[i]) + lanes::cross(cm, h_lin);
        const V3 ia_lin = (acc_lin[i] - lanes::cross(cm, acc_ang[i])) * m;
        const V3 ia_ang = lanes::times(inertia_i, acc_ang[i]) + lanes::cross(cm, ia_lin);
        f_lin[i] = ia_lin + lanes::cross(ang[i], h_lin);
        f_ang[i] = ia_ang + lanes::cross(ang[i], h_ang) + lanes::cross(lin[i], h_lin);
      }
      for (size_t i = n - 1; i >= 1; --i) {
        const Pack t = lanes::dot(lanes::constant(axis[i]), f_ang[i]);
        for (size_t l = 0; l < lanes_used; ++l) tau[(start + l) * nv + column[i]] = t[l];
        const int up = parent[i];
        if (up == 0) continue;
        // liMi.act(f_i): into the parent's frame.
        const V3 fl = lanes::times(rotation[i], lanes::turned(axis[i], cosine[i], sine[i], f_lin[i]));
        const V3 fn = lanes::times(rotation[i], lanes::turned(axis[i], cosine[i], sine[i], f_ang[i]));
        f_lin[up] = f_lin[up] + fl;
        f_ang[up] = f_ang[up] + fn + lanes::cross(translation[i], fl);
      }
    }
  }
};
