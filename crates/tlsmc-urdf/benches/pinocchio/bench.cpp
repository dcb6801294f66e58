// Pinocchio's C++ RNEA, CRBA and ABA on the shipped arms, timed like examples/time_dynamics.rs (64
// pseudo-random states in turn), for the side-by-side figures in BENCHMARKS.md. Built and run
// by run.sh, never by the test suite.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/parsers/urdf.hpp>

using namespace pinocchio;

// Best of BATCHES batches of CALLS calls (environment; default 7 x 100k): the batch least
// disturbed by the other load on the machine. Many short batches resist a busy machine better.
static long env_or(const char* name, long fallback) {
  const char* v = std::getenv(name);
  return v ? std::atol(v) : fallback;
}

template <class F>
double ns_per_call(F&& f) {
  const long batches = env_or("BATCHES", 7), calls = env_or("CALLS", 100000);
  double best = 1e30;
  for (long rep = 0; rep < batches; ++rep) {
    auto t0 = std::chrono::steady_clock::now();
    for (long k = 0; k < calls; ++k) f(static_cast<int>(k));
    auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double, std::nano>(t1 - t0).count() / static_cast<double>(calls));
  }
  return best;
}

int main(int argc, char** argv) {
  for (int a = 1; a + 1 < argc; a += 2) {
    std::string name = argv[a], path = argv[a + 1];
    Model full;
    pinocchio::urdf::buildModel(path, full);
    std::vector<JointIndex> locked;
    for (JointIndex j = 1; j < (JointIndex)full.njoints; ++j)
      if (full.names[j].find("finger") != std::string::npos) locked.push_back(j);
    Model model = locked.empty() ? full : buildReducedModel(full, locked, neutral(full));
    Data data(model);
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-3.0, 3.0);
    std::vector<Eigen::VectorXd> q, v, x;
    for (int i = 0; i < 64; ++i) {
      Eigen::VectorXd a(model.nv), b(model.nv), c(model.nv);
      for (int j = 0; j < model.nv; ++j) { a[j] = u(rng); b[j] = u(rng); c[j] = u(rng); }
      q.push_back(a); v.push_back(b); x.push_back(c);
    }
    double sink = 0;
    double t_rnea = ns_per_call([&](int k) { sink += rnea(model, data, q[k & 63], v[k & 63], x[k & 63])[0]; });
    double t_crba = ns_per_call([&](int k) { sink += crba(model, data, q[k & 63])(0, 0); });
    double t_aba = ns_per_call([&](int k) { sink += aba(model, data, q[k & 63], v[k & 63], x[k & 63])[0]; });
    std::printf("%s (%d joints): rnea %.0f ns, crba %.0f ns, aba %.0f ns (sink %g)\n", name.c_str(), model.nv, t_rnea, t_crba, t_aba, sink);
  }
  return 0;
}
