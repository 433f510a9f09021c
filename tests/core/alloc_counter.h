// Counts heap allocations made by the current thread, to prove hot paths allocate nothing.
// The replacement operator new lives in alloc_counter.cc and is linked into the test binary.
#ifndef POSECAST_TESTS_CORE_ALLOC_COUNTER_H_
#define POSECAST_TESTS_CORE_ALLOC_COUNTER_H_

#include <cstdint>

namespace posecast::testing {

// Allocations by this thread since it started.
uint64_t ThreadAllocationCount();

class AllocationScope {
 public:
  AllocationScope() : start_(ThreadAllocationCount()) {}
  uint64_t allocations() const { return ThreadAllocationCount() - start_; }

 private:
  uint64_t start_;
};

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_CORE_ALLOC_COUNTER_H_
