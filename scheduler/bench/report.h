// What `pianola bench scheduler` prints: a table (or one JSON object) of the fleet sizes' reports
// against the baseline, and whether the targets were met.
#pragma once

#include <cstdint>
#include <vector>

#include "scheduler/bench/baseline.h"
#include "scheduler/bench/coordinator.h"

namespace pianola::scheduler_bench {

// Grants/s the fleet asks for when every grant is instant: n workers, each taking work_ms on average.
double offered(const Config& c, uint32_t n);
// Memory that stays flat: at each fleet size, the scheduler's RSS after its last round is within
// max(2 MiB, 10%) of that after its second (see report.cpp).
bool memory_flat(const SizeReport& r);
// No error, no job lost, none granted twice, leases as the workers saw them.
bool nothing_lost(const SizeReport& r);

// db_final: the database's bytes at the end.
void print_json(const Config& c, const Baseline& base, const std::vector<SizeReport>& reports, uint64_t db_final);
void print_text(const Config& c, const Baseline& base, const std::vector<SizeReport>& reports, uint64_t db_final);

}  // namespace pianola::scheduler_bench
