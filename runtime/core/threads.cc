#include "core/threads.h"

#include <ATen/Parallel.h>
#include <dlfcn.h>

namespace fusion {

bool set_compute_threads(int threads) {
  at::set_num_threads(threads);
  // Looked up rather than linked: LibTorch reaches the BLAS through libblas.so.3, whichever
  // implementation the system's alternatives chose.
  using SetThreads = void (*)(int);
  void* symbol = dlsym(RTLD_DEFAULT, "openblas_set_num_threads");
  if (symbol == nullptr) return false;
  reinterpret_cast<SetThreads>(symbol)(threads);
  return true;
}

}  // namespace fusion
