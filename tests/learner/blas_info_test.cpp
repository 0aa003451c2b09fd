// What the learner reports about its BLAS (learner/blas_info.h), in a process that has loaded
// libtorch and with it libblas.so.3 (OpenBLAS, as deploy/install-deps.sh selects it).
#include "learner/blas_info.h"

#include <string>

#include <gtest/gtest.h>

#include "learner/droq.h"

namespace pianola::learner {
namespace {

TEST(BlasInfo, NamesTheOpenBlasKernelAndWarnsOnlyWhenTheCpuCouldDoBetter) {
  DroqConfig config;
  config.hidden = 8;
  DroqAgent agent(config, 12, 3, 1);  // makes sure libtorch (and its BLAS) is loaded and used
  const BlasInfo b = blas_info();
  ASSERT_TRUE(b.openblas) << "libblas.so.3 should be OpenBLAS here (deploy/install-deps.sh)";
  ASSERT_FALSE(b.core.empty());
  EXPECT_NE(b.config.find(b.core), std::string::npos) << b.config;
  EXPECT_NE(b.summary().find("kernel " + b.core), std::string::npos) << b.summary();
  const bool avx512_kernel = b.core == "SkylakeX" || b.core == "Cooperlake" || b.core == "SapphireRapids";
  if (b.cpu_avx512 && !avx512_kernel) {
    EXPECT_NE(b.warning.find("runs its " + b.core + " kernel although this CPU has AVX-512"), std::string::npos)
        << b.warning;
  } else {
    EXPECT_TRUE(b.warning.empty()) << b.warning;
  }
}

}  // namespace
}  // namespace pianola::learner
