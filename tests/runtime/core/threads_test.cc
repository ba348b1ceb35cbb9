#include "core/threads.h"

#include <ATen/Parallel.h>
#include <dlfcn.h>
#include <gtest/gtest.h>

namespace fusion {
namespace {

// OpenBLAS's own count, where OpenBLAS is the BLAS LibTorch reaches (0: it is not).
int openblas_threads() {
  void* symbol = dlsym(RTLD_DEFAULT, "openblas_get_num_threads");
  return symbol ? reinterpret_cast<int (*)()>(symbol)() : 0;
}

TEST(ThreadsTest, SetsLibTorchsThreadsAndOpenBlassToo) {
  const int before = at::get_num_threads(), blas_before = openblas_threads();
  const bool blas = set_compute_threads(1);
  EXPECT_EQ(at::get_num_threads(), 1);
  // The project's machines run OpenBLAS (tools/setup.sh installs libopenblas0-pthread).
  EXPECT_TRUE(blas);
  EXPECT_EQ(openblas_threads(), 1);
  set_compute_threads(2);
  EXPECT_EQ(at::get_num_threads(), 2);
  EXPECT_EQ(openblas_threads(), 2);
  set_compute_threads(before);
  if (void* set = dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))
    reinterpret_cast<void (*)(int)>(set)(blas_before);
}

}  // namespace
}  // namespace fusion
