#pragma once
// Counts heap allocations (malloc, calloc, realloc, aligned variants) made while armed, in the
// whole process. Link qm_allocation_counter into a test or benchmark binary only: it replaces
// glibc's malloc family with counting wrappers around the __libc_* implementations (glibc
// supports replacing malloc this way). Never into a library or a process of the stack.
namespace qm {

class AllocationCounter {
 public:
  AllocationCounter();   // armed from construction, counting from zero
  ~AllocationCounter();  // disarms
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  long count() const;  // allocations since construction
};

}  // namespace qm
