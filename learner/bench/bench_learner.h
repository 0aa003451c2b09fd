// `pianola bench learner`: DroQ updates/s and achieved FLOP/s against a large single-thread GEMM
// (libtorch sgemm) measured in the same run. Target >= 0.6 of the GEMM rate on one thread.
#pragma once

namespace pianola::learner {

// argv as given to `pianola bench learner ...` (argv[1] "bench", argv[2] "learner").
int bench_learner_main(int argc, char** argv);

}  // namespace pianola::learner
