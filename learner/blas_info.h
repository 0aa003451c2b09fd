// Which BLAS the learner's matrix products run on. Debian's libtorch calls whatever libblas.so.3 the
// alternatives system selects; OpenBLAS picks a kernel for the CPU at load time unless
// OPENBLAS_CORETYPE forces one. pianola never overrides a user's BLAS settings: it reports what ran
// (the learner logs it, `pianola bench learner` prints it) and says when the kernel is slower than
// the CPU supports. Thread safety: pure, call from any thread.
#pragma once

#include <string>

namespace pianola::learner {

struct BlasInfo {
  bool openblas = false;    // libblas.so.3 in this process is OpenBLAS (its symbols are found)
  std::string core;         // OpenBLAS's kernel, e.g. "Cooperlake", "SkylakeX", "Haswell" ("" if not OpenBLAS)
  std::string config;       // openblas_get_config(), e.g. "OpenBLAS 0.3.21 ... USE_OPENMP Cooperlake ..."
  bool cpu_avx512 = false;  // the CPU has AVX-512 (F, BW, DQ, VL: what OpenBLAS's AVX-512 kernels need)
  std::string warning;      // non-empty when the BLAS in use is slower than this CPU allows, and why

  // One line for logs and benchmarks, e.g. "OpenBLAS 0.3.21 ... Cooperlake (CPU: AVX-512)".
  std::string summary() const;
};

// Looks the OpenBLAS symbols up in the running process (libtorch has loaded libblas.so.3 by then).
BlasInfo blas_info();

}  // namespace pianola::learner
