#include "allocation_counter.hpp"

#include <cerrno>
#include <cstdlib>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define CABLECUE_ALLOCATION_HOOK_SANITIZER 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define CABLECUE_ALLOCATION_HOOK_SANITIZER 1
#endif
#endif

namespace {
// Plain (trivially initialised) thread-locals: safe to touch from inside malloc.
thread_local std::size_t g_allocations = 0;
thread_local std::size_t g_seen = 0;
thread_local int g_active = 0;

inline void note_allocation() noexcept {
  ++g_seen;
  if (g_active > 0) ++g_allocations;
}
}  // namespace

#ifdef CABLECUE_ALLOCATION_HOOK_SANITIZER
// The sanitizer runtimes call these on every allocation (malloc family and operator new alike).
extern "C" int __sanitizer_install_malloc_and_free_hooks(
    void (*malloc_hook)(const volatile void*, std::size_t),
    void (*free_hook)(const volatile void*));
namespace {
void on_malloc(const volatile void*, std::size_t) {
  note_allocation();
}
void on_free(const volatile void*) {}
const int g_installed = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
}  // namespace
#else
// glibc lets a program replace malloc, free, calloc and realloc (and the aligned variants); each
// forwards to glibc's own allocator, so memory from either side is compatible. operator new of
// the C++ library allocates through malloc and is therefore counted too.
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void __libc_free(void* p);

void* malloc(std::size_t size) {
  note_allocation();
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  note_allocation();
  return __libc_calloc(count, size);
}
void* realloc(void* p, std::size_t size) {
  note_allocation();
  return __libc_realloc(p, size);
}
void free(void* p) {
  __libc_free(p);
}
void* memalign(std::size_t alignment, std::size_t size) {
  note_allocation();
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  note_allocation();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) return EINVAL;
  note_allocation();
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
}
#endif

namespace cablecue::testing {

AllocationCounter::AllocationCounter() : start_(g_allocations) {
  ++g_active;
}
AllocationCounter::~AllocationCounter() {
  --g_active;
}
std::size_t AllocationCounter::count() const {
  return g_allocations - start_;
}

AllocationPause::AllocationPause() : saved_(g_active) {
  g_active = 0;
}
AllocationPause::~AllocationPause() {
  g_active = saved_;
}

std::size_t allocations_seen() {
  return g_seen;
}

}  // namespace cablecue::testing
