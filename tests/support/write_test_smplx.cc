// fusion-test-smplx OUT.npz [EXTRA_VERTICES]: writes the tests' small SMPL-X model
// (test_smplx.h) for the tests that run the real programs (the browser test's mesh).
#include <cstdio>
#include <cstdlib>

#include "support/test_smplx.h"

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fputs("usage: fusion-test-smplx OUT.npz [EXTRA_VERTICES]\n", stderr);
    return 2;
  }
  fusion::testing::TestSmplxSpec spec;
  if (argc == 3) spec.extra_vertices = std::atoi(argv[2]);
  if (spec.extra_vertices < 3 || spec.extra_vertices > 100000) {
    std::fputs("fusion-test-smplx: EXTRA_VERTICES must be in [3, 100000]\n", stderr);
    return 2;
  }
  const fusion::Status s = fusion::testing::make_test_smplx(spec).write(argv[1]);
  if (!s.ok()) {
    std::fprintf(stderr, "fusion-test-smplx: %s\n", s.message().c_str());
    return 1;
  }
  return 0;
}
