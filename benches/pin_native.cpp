// Native Pinocchio timings for benches/compare.py.
//
// Built by compare.py against the headers and libraries of the `pin` wheel (cmeel.prefix)
// and `cmeel-eigen`; never by cargo. It reads a case file written by compare.py (the very
// Pinocchio models the Python side uses, saved with Model::saveToBinary, plus the states),
// times each operation over `samples` batches of `batch` calls, and prints one JSON object a
// line: {"case", "op", "min_ns", "median_ns", "max_ns", "check"} (ns per call; "check" is a
// few output numbers compare.py compares with the Python results, so a wrong model load is
// caught).
//
// Case file, whitespace separated:
//   timing <samples> <batch>
//   arm <label> <model.bin> <frame_id> <nv> q[nv] v[nv] a[nv] tau[nv]
//   dual <label> <model.bin> <nq> <nv> q[nq] v[nv] tau[nv] <nc>
//        nc times: <joint1> R1[9 row-major] p1[3] <joint2> R2[9] p2[3]
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/constrained-dynamics-derivatives.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/delassus.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Eigen::MatrixXd;
using Eigen::VectorXd;

static int g_samples = 50;
static int g_batch = 1000;
static volatile double g_sink = 0.0;

static VectorXd read_vec(std::istream &in, int n) {
  VectorXd v(n);
  for (int i = 0; i < n; ++i) in >> v[i];
  return v;
}

static pin::SE3 read_se3(std::istream &in) {
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) in >> R(r, c);
  Eigen::Vector3d p;
  in >> p[0] >> p[1] >> p[2];
  return pin::SE3(R, p);
}

template <typename F>
static void time_op(const std::string &label, const std::string &op, F f, const VectorXd &check) {
  for (int i = 0; i < g_batch; ++i) f();  // warm-up
  std::vector<double> per_call;
  per_call.reserve(g_samples);
  for (int s = 0; s < g_samples; ++s) {
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < g_batch; ++i) f();
    auto t1 = std::chrono::steady_clock::now();
    per_call.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / g_batch);
  }
  std::sort(per_call.begin(), per_call.end());
  double med = per_call[per_call.size() / 2];
  if (per_call.size() % 2 == 0) med = 0.5 * (med + per_call[per_call.size() / 2 - 1]);
  std::printf("{\"case\": \"%s\", \"op\": \"%s\", \"min_ns\": %.3f, \"median_ns\": %.3f, \"max_ns\": %.3f, \"check\": [",
              label.c_str(), op.c_str(), per_call.front(), med, per_call.back());
  for (int i = 0; i < check.size(); ++i) std::printf(i ? ", %.17g" : "%.17g", check[i]);
  std::printf("]}\n");
  std::fflush(stdout);
}

static VectorXd flat(const MatrixXd &m) { return Eigen::Map<const VectorXd>(m.data(), m.size()); }

static void run_arm(std::istream &in) {
  std::string label, path;
  int fid, nv;
  in >> label >> path >> fid >> nv;
  VectorXd q = read_vec(in, nv), v = read_vec(in, nv), a = read_vec(in, nv), tau = read_vec(in, nv);
  pin::Model model;
  model.loadFromBinary(path);
  pin::Data data(model);
  const auto frame = static_cast<pin::FrameIndex>(fid);

  time_op(label, "rnea", [&] { g_sink += pin::rnea(model, data, q, v, a)[0]; }, pin::rnea(model, data, q, v, a));
  time_op(label, "crba", [&] { g_sink += pin::crba(model, data, q)(0, 0); }, [&] {
    MatrixXd M = pin::crba(model, data, q);
    M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
    return VectorXd(flat(M));
  }());
  time_op(label, "aba", [&] { g_sink += pin::aba(model, data, q, v, tau)[0]; }, pin::aba(model, data, q, v, tau));
  pin::Data::Matrix6x J = pin::Data::Matrix6x::Zero(6, nv);
  pin::computeFrameJacobian(model, data, q, frame, pin::LOCAL_WORLD_ALIGNED, J);
  time_op(label, "jacobian", [&] {
    pin::computeFrameJacobian(model, data, q, frame, pin::LOCAL_WORLD_ALIGNED, J);
    g_sink += J(0, 0);
  }, flat(J));
  // J M⁻¹ Jᵀ at the tool: the Delassus matrix of one CONTACT_6D constraint on the tool frame
  // (in the tool frame, as Python's computeDelassusMatrix returns it; rotating it to world
  // axes is not timed on either side).
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pin::RigidConstraintModel) tcm;
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pin::RigidConstraintData) tcd;
  tcm.emplace_back(pin::CONTACT_6D, model, model.frames[frame].parentJoint, model.frames[frame].placement,
                   pin::LOCAL);
  for (auto &cm : tcm) tcd.emplace_back(cm);
  pin::Data ddata(model);
  pin::initConstraintDynamics(model, ddata, tcm, tcd);
  MatrixXd Del = MatrixXd::Zero(6, 6);
  pin::computeDelassusMatrix(model, ddata, q, tcm, tcd, Del, 0.0);
  time_op(label, "jminvjt", [&] {
    pin::computeDelassusMatrix(model, ddata, q, tcm, tcd, Del, 0.0);
    g_sink += Del(0, 0);
  }, flat(Del));
  // The dynamics derivatives; the check is [∂/∂q, ∂/∂v] column-major.
  MatrixXd dq = MatrixXd::Zero(nv, nv), dv = MatrixXd::Zero(nv, nv), dx = MatrixXd::Zero(nv, nv);
  auto both = [&] {
    MatrixXd m(nv, 2 * nv);
    m << dq, dv;
    return VectorXd(flat(m));
  };
  pin::computeRNEADerivatives(model, data, q, v, a, dq, dv, dx);
  time_op(label, "rnea_derivatives", [&] {
    pin::computeRNEADerivatives(model, data, q, v, a, dq, dv, dx);
    g_sink += dq(0, 0);
  }, both());
  pin::computeABADerivatives(model, data, q, v, tau, dq, dv, dx);
  time_op(label, "aba_derivatives", [&] {
    pin::computeABADerivatives(model, data, q, v, tau, dq, dv, dx);
    g_sink += dq(0, 0);
  }, both());
}

static void run_dual(std::istream &in) {
  std::string label, path;
  int nq, nv, nc;
  in >> label >> path >> nq >> nv;
  VectorXd q = read_vec(in, nq), v = read_vec(in, nv), tau = read_vec(in, nv);
  in >> nc;
  pin::Model model;
  model.loadFromBinary(path);
  pin::Data data(model);
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pin::RigidConstraintModel) cms;
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pin::RigidConstraintData) cds;
  for (int k = 0; k < nc; ++k) {
    int j1, j2;
    in >> j1;
    pin::SE3 p1 = read_se3(in);
    in >> j2;
    pin::SE3 p2 = read_se3(in);
    cms.emplace_back(pin::CONTACT_6D, model, j1, p1, j2, p2, pin::LOCAL);
  }
  for (auto &cm : cms) cds.emplace_back(cm);
  pin::initConstraintDynamics(model, data, cms, cds);
  // Pinocchio's fastest exact setting: no proximal regularisation (mu = 0), one iteration.
  pin::ProximalSettings prox(1e-12, 0.0, 1);
  VectorXd a = pin::constraintDynamics(model, data, q, v, tau, cms, cds, prox);
  time_op(label, "constraint_dynamics",
          [&] { g_sink += pin::constraintDynamics(model, data, q, v, tau, cms, cds, prox)[0]; }, a);
  // The derivatives of the constrained forward dynamics, with the forward dynamics they need
  // first (as chaindyn's call computes both); the check is ∂q̈/∂τ column-major.
  pin::constraintDynamics(model, data, q, v, tau, cms, cds, prox);
  pin::computeConstraintDynamicsDerivatives(model, data, cms, cds, prox);
  time_op(label, "constraint_dynamics_derivatives", [&] {
    pin::constraintDynamics(model, data, q, v, tau, cms, cds, prox);
    pin::computeConstraintDynamicsDerivatives(model, data, cms, cds, prox);
    g_sink += data.ddq_dq(0, 0);
  }, flat(data.ddq_dtau));
}

int main(int argc, char **argv) {
  if (argc != 2) {
    std::cerr << "usage: pin_native CASEFILE\n";
    return 2;
  }
  std::ifstream in(argv[1]);
  std::string kind;
  while (in >> kind) {
    if (kind == "timing") {
      in >> g_samples >> g_batch;
    } else if (kind == "arm") {
      run_arm(in);
    } else if (kind == "dual") {
      run_dual(in);
    } else {
      std::cerr << "unknown record " << kind << "\n";
      return 2;
    }
  }
  return 0;
}
