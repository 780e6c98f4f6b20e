// The quadrics the simplifier sums and evaluates: Garland & Heckbert's distance quadric, in
// double precision to work with and in single precision as stored per position, and Hoppe's
// attribute quadric. Internal to simplify/.
#pragma once

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace meshlod::simplifier {

using Vec3d = Eigen::Vector3d;

// Symmetric 4x4 quadric in the upper triangle: the squared distance to a set of weighted
// planes is v^T A v + 2 b.v + c. `weight` is the total weight (area) it stands for.
struct Quadric {
  double a00 = 0, a01 = 0, a02 = 0, a11 = 0, a12 = 0, a22 = 0, b0 = 0, b1 = 0, b2 = 0, c = 0, weight = 0;

  static Quadric plane(const Vec3d& n, double d, double w) {  // n.x + d = 0, |n| = 1
    Quadric q;
    q.a00 = w * n.x() * n.x(), q.a01 = w * n.x() * n.y(), q.a02 = w * n.x() * n.z();
    q.a11 = w * n.y() * n.y(), q.a12 = w * n.y() * n.z(), q.a22 = w * n.z() * n.z();
    q.b0 = w * n.x() * d, q.b1 = w * n.y() * d, q.b2 = w * n.z() * d, q.c = w * d * d;
    q.weight = w;
    return q;
  }
  Quadric& operator+=(const Quadric& o) {
    a00 += o.a00, a01 += o.a01, a02 += o.a02, a11 += o.a11, a12 += o.a12, a22 += o.a22;
    b0 += o.b0, b1 += o.b1, b2 += o.b2, c += o.c, weight += o.weight;
    return *this;
  }
  double evaluate(const Vec3d& v) const {
    const double x = v.x(), y = v.y(), z = v.z();
    return a00 * x * x + 2 * a01 * x * y + 2 * a02 * x * z + a11 * y * y + 2 * a12 * y * z + a22 * z * z +
           2 * (b0 * x + b1 * y + b2 * z) + c;
  }
  Eigen::Matrix3d matrix() const {
    Eigen::Matrix3d m;
    m << a00, a01, a02, a01, a11, a12, a02, a12, a22;
    return m;
  }
  Vec3d vector() const { return {b0, b1, b2}; }
  // The same quadric for coordinates taken from an origin moved by -delta (x = x' + delta).
  Quadric shifted(const Vec3d& delta) const {
    Quadric q = *this;
    const Vec3d ad = matrix() * delta;
    q.b0 += ad.x(), q.b1 += ad.y(), q.b2 += ad.z();
    q.c += 2 * vector().dot(delta) + delta.dot(ad);
    return q;
  }
};

inline Quadric operator+(Quadric a, const Quadric& b) {
  return a += b;
}

// A quadric as stored per position, in single precision and in a frame centred on the
// position: there its terms are of the size of the errors they measure, so they keep their
// precision, where in a frame centred on the model c and b.v would cancel to a few digits.
struct StoredQuadric {
  float a00 = 0, a01 = 0, a02 = 0, a11 = 0, a12 = 0, a22 = 0, b0 = 0, b1 = 0, b2 = 0, c = 0, weight = 0;

  StoredQuadric() = default;
  explicit StoredQuadric(const Quadric& q)
      : a00(float(q.a00)),
        a01(float(q.a01)),
        a02(float(q.a02)),
        a11(float(q.a11)),
        a12(float(q.a12)),
        a22(float(q.a22)),
        b0(float(q.b0)),
        b1(float(q.b1)),
        b2(float(q.b2)),
        c(float(q.c)),
        weight(float(q.weight)) {}
  Quadric expand() const { return {a00, a01, a02, a11, a12, a22, b0, b1, b2, c, weight}; }
};

// Error of a quadric at v as a distance: the weighted RMS distance to its planes.
inline double quadric_distance(const Quadric& q, const Vec3d& v) {
  return q.weight > 0 ? std::sqrt(std::max(0.0, q.evaluate(v)) / q.weight) : 0.0;
}

// The minimiser of q, if the system is well conditioned and the point stays near the edge;
// otherwise the minimiser on the segment [a, b].
inline Vec3d optimal_point(const Quadric& q, const Vec3d& a, const Vec3d& b) {
  const Eigen::Matrix3d m = q.matrix();
  // det > eps trace^3 implies smallest / largest eigenvalue > eps (the matrix is positive
  // semi-definite): a cheap conditioning test. Flat or cylindrical neighbourhoods fail it.
  const double trace = m.trace();
  const double det = m.determinant();
  if (trace > 0 && det > 1e-6 * trace * trace * trace) {
    const Vec3d v = m.inverse() * -q.vector();
    const double reach = 2.0 * (b - a).norm();
    if (v.allFinite() && (v - 0.5 * (a + b)).squaredNorm() <= reach * reach) return v;
  }
  // Along the segment: minimise q(a + t (b - a)), a quadratic in t.
  const Vec3d d = b - a;
  const double curvature = d.dot(m * d);
  const double slope = d.dot(m * a + q.vector());
  const double t = curvature > 0 ? std::clamp(-slope / curvature, 0.0, 1.0) : 0.5;
  return a + t * d;
}

// Attribute quadrics after Hoppe ("New quadric metric for simplifying meshes with appearance
// attributes", 1999): each face carries, per attribute channel j, the linear field
// s_j(p) = g_j.p + d_j that interpolates its corners; a wedge sums area * (s_j(v) - s_j)^2
// over the faces around it and its channels. For a vertex at v the best value of channel j is
// s_j* = (e_j.v + f_j) / w, with w the area, and what is left is the attribute error (with v
// and s_j relative to the wedge's reference, as the stored quadrics are: see
// Simplifier::attribute_quadrics_).
// Channels are pre-multiplied by their weight. As in Hoppe's paper, the sums that do not meet
// a channel's value s_j (of a g g^T, a d g and a d^2) are summed over the channels too, and
// only e_j and f_j are kept per channel: 10 + 4 m numbers per wedge, where a quadric of its
// own per channel would take 14 m.
constexpr size_t kMaxChannels = 11;  // normal xyz, uv0 uv, uv1 uv, rgba
struct AttributeQuadric {
  static constexpr size_t kShared = 10;  // m, gd and dd
  double m[6] = {0, 0, 0, 0, 0, 0};      // sum_j sum a g_j g_j^T: xx xy xz yy yz zz
  double gd[3] = {0, 0, 0};              // sum_j sum a d_j g_j
  double dd = 0;                         // sum_j sum a d_j^2
  double e[kMaxChannels][3] = {};        // sum a g_j
  double f[kMaxChannels] = {};           // sum a d_j

  static size_t floats(size_t channels) { return kShared + 4 * channels; }
  // As stored, in single precision (see Simplifier::attribute_quadric).
  void load(const float* q, size_t channels) {
    std::copy(q, q + 6, m), std::copy(q + 6, q + 9, gd), dd = q[9];
    for (size_t j = 0; j < channels; ++j)
      std::copy(q + kShared + 4 * j, q + kShared + 4 * j + 3, e[j]), f[j] = q[kShared + 4 * j + 3];
  }
  void store(float* q, size_t channels) const {
    std::copy(m, m + 6, q), std::copy(gd, gd + 3, q + 6), q[9] = float(dd);
    for (size_t j = 0; j < channels; ++j)
      std::copy(e[j], e[j] + 3, q + kShared + 4 * j), q[kShared + 4 * j + 3] = float(f[j]);
  }
  // One face's field g.p + d of channel j, over the area `area`.
  void add_face(size_t j, const Vec3d& g, double d, double area) {
    const double ag[3] = {area * g.x(), area * g.y(), area * g.z()};
    m[0] += ag[0] * g.x(), m[1] += ag[0] * g.y(), m[2] += ag[0] * g.z();
    m[3] += ag[1] * g.y(), m[4] += ag[1] * g.z(), m[5] += ag[2] * g.z();
    for (int k = 0; k < 3; ++k) gd[k] += d * ag[k], e[j][k] += ag[k];
    dd += area * d * d;
    f[j] += area * d;
  }
  void add(const AttributeQuadric& o, size_t channels) {
    for (int k = 0; k < 6; ++k) m[k] += o.m[k];
    for (int k = 0; k < 3; ++k) gd[k] += o.gd[k];
    dd += o.dd;
    for (size_t j = 0; j < channels; ++j) {
      for (int k = 0; k < 3; ++k) e[j][k] += o.e[j][k];
      f[j] += o.f[j];
    }
  }
  // The same quadric, of total area `area`, for points and values taken relative to a
  // reference moved by delta and value_delta[j]: each face's d_j becomes
  // d_j + g_j.delta - value_delta[j].
  void reframe(double area, const Vec3d& delta, const double* value_delta, size_t channels) {
    const double x = delta.x(), y = delta.y(), z = delta.z();
    const double m_delta[3] = {m[0] * x + m[1] * y + m[2] * z, m[1] * x + m[3] * y + m[4] * z,
                               m[2] * x + m[4] * y + m[5] * z};
    dd += 2 * (gd[0] * x + gd[1] * y + gd[2] * z) + m_delta[0] * x + m_delta[1] * y + m_delta[2] * z;
    for (int k = 0; k < 3; ++k) gd[k] += m_delta[k];
    for (size_t j = 0; j < channels; ++j) {
      const double rho = value_delta[j], e_delta = e[j][0] * x + e[j][1] * y + e[j][2] * z;
      dd += -2 * rho * (f[j] + e_delta) + rho * rho * area;
      for (int k = 0; k < 3; ++k) gd[k] -= rho * e[j][k];
      f[j] += e_delta - rho * area;
    }
  }
};

// Evaluations straight from the stored floats (an expanded copy on the stack costs more to
// read back than the arithmetic): sum_j sum a (g_j.v + d_j)^2, and sum a (g_j.v + d_j).
inline double attribute_squares(const float* q, const Vec3d& v) {
  const double x = v.x(), y = v.y(), z = v.z();
  return double(q[0]) * x * x + 2 * double(q[1]) * x * y + 2 * double(q[2]) * x * z + double(q[3]) * y * y +
         2 * double(q[4]) * y * z + double(q[5]) * z * z +
         2 * (double(q[6]) * x + double(q[7]) * y + double(q[8]) * z) + double(q[9]);
}
inline double attribute_sum(const float* q, size_t j, const Vec3d& v) {
  const float* c = q + AttributeQuadric::kShared + 4 * j;
  return double(c[0]) * v.x() + double(c[1]) * v.y() + double(c[2]) * v.z() + double(c[3]);
}

}  // namespace meshlod::simplifier
