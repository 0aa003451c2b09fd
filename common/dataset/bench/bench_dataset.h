// pianola bench dataset: RP1M++ shards on disk. Bytes per stored step against the naive float32
// record, the writer's rate against a raw HDF5 write of the same float bytes in the same directory,
// and the reader's and the window sampler's rates, from synthetic but realistic data (synthetic.h).
#pragma once

namespace pianola {

int bench_dataset_main(int argc, char** argv);  // bench_dataset.cpp

}  // namespace pianola
