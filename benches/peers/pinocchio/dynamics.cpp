// Pinocchio's RNEA, CRBA and ABA per call on the course cobot (root → link_6), the state of
// `cargo bench --bench dynamics`; the median of 15 batches of 200,000 calls. Built and run
// by `run.sh` beside this file.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

template <class F> double median_ns(F &&call) {
  const int calls = 200000;
  std::vector<double> batches;
  for (int b = 0; b < 15; ++b) {
    auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < calls; ++i) call();
    auto end = std::chrono::steady_clock::now();
    batches.push_back(std::chrono::duration<double, std::nano>(end - start).count() / calls);
  }
  std::sort(batches.begin(), batches.end());
  return batches[batches.size() / 2];
}

int main(int argc, char **argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s Cobot.urdf\n", argv[0]);
    return 2;
  }
  pinocchio::Model model;
  pinocchio::urdf::buildModel(argv[1], model);
  pinocchio::Data data(model);
  Eigen::VectorXd q(model.nq), v(model.nv), a(model.nv);
  for (int i = 0; i < model.nv; ++i) {
    q[i] = 0.3 + 0.1 * i;
    v[i] = 0.5 - 0.2 * i;
    a[i] = 1.0 - 0.3 * i;
  }
  volatile double sink = 0;
  double rnea = median_ns([&] {
    pinocchio::rnea(model, data, q, v, a);
    sink = sink + data.tau[0];
  });
  double crba = median_ns([&] {
    pinocchio::crba(model, data, q, pinocchio::Convention::WORLD);
    sink = sink + data.M(0, 0);
  });
  // ABA with the gravity torques at q, as the Rust bench's forward dynamics has.
  Eigen::VectorXd tau = pinocchio::computeGeneralizedGravity(model, data, q);
  double aba = median_ns([&] {
    pinocchio::aba(model, data, q, v, tau);
    sink = sink + data.ddq[0];
  });
  std::printf("pinocchio %s nv=%d rnea_ns=%.1f crba_ns=%.1f aba_ns=%.1f\n", PINOCCHIO_VERSION, model.nv, rnea, crba,
              aba);
  return 0;
}
