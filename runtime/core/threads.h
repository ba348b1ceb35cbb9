// The process's compute threads: LibTorch's intra-op pool and the BLAS's own.
//
// OpenBLAS keeps a pool of its own, sized when it loads (from OPENBLAS_NUM_THREADS, else
// OMP_NUM_THREADS, else the cores), which at::set_num_threads() leaves alone: a service that asks
// for one optimiser thread on two cores otherwise runs every matrix product on two, against its
// own transport thread. Call once, before the first tensor work.
#pragma once

namespace fusion {

// Sets LibTorch's threads to `threads` and, where the BLAS is OpenBLAS, its threads too. Returns
// whether the BLAS took it (false when the BLAS is another, which has no such call).
bool set_compute_threads(int threads);

}  // namespace fusion
