#include "learner/blas_info.h"

#include <array>
#include <cstdlib>
#include <dlfcn.h>
#include <string_view>

namespace pianola::learner {
namespace {

// OpenBLAS 0.3.21's kernels that use AVX-512.
constexpr std::array<std::string_view, 3> kAvx512Cores = {"SkylakeX", "Cooperlake", "SapphireRapids"};

using StringFn = char* (*)();

std::string call(const char* symbol) {
  void* f = dlsym(RTLD_DEFAULT, symbol);
  if (f == nullptr) return "";
  const char* s = reinterpret_cast<StringFn>(f)();
  return s == nullptr ? "" : s;
}

}  // namespace

BlasInfo blas_info() {
  BlasInfo b;
  b.cpu_avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                 __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
  b.config = call("openblas_get_config");
  b.core = call("openblas_get_corename");
  b.openblas = !b.config.empty();
  if (!b.openblas) {
    b.warning =
        "libblas.so.3 is not OpenBLAS: the reference BLAS is about 300x slower for these sizes "
        "(deploy/install-deps.sh selects OpenBLAS)";
    return b;
  }
  bool avx512_core = false;
  for (std::string_view c : kAvx512Cores) avx512_core = avx512_core || b.core == c;
  if (b.cpu_avx512 && !avx512_core) {
    const char* forced = std::getenv("OPENBLAS_CORETYPE");
    b.warning = "OpenBLAS runs its " + b.core + " kernel although this CPU has AVX-512" +
                (forced != nullptr ? " (OPENBLAS_CORETYPE=" + std::string(forced) + " forces it)" : std::string()) +
                "; without the override OpenBLAS picks an AVX-512 kernel (2-core EPYC VM: 2048^2 GEMM 150-170 GFLOP/s "
                "against 91)";
  }
  return b;
}

std::string BlasInfo::summary() const {
  if (!openblas) return "not OpenBLAS";
  return config + " (kernel " + core + "; CPU " + (cpu_avx512 ? "has" : "lacks") + " AVX-512)";
}

}  // namespace pianola::learner
