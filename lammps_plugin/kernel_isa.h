/* -*- c++ -*- ----------------------------------------------------------
   wetgran - instruction set of the hot loops

   The pair loop and the Gear loops are compiled twice: for the baseline
   x86-64 of the build and for x86-64-v3 (AVX2, BMI2; Haswell, Zen and
   newer).  The copy is chosen at run time from the CPU.  The plugin is
   built with -ffp-contract=off, so neither copy fuses a multiply and an
   add: both perform the same IEEE operations in the same order and give
   the same results to the bit; the v3 copy needs fewer instructions.

   The environment variable WETGRAN_KERNEL overrides the choice:
   auto (default), baseline, or x86-64-v3.
------------------------------------------------------------------------- */

#ifndef WETGRAN_KERNEL_ISA_H
#define WETGRAN_KERNEL_ISA_H

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

// GCC 12 and newer know x86-64-v3 both as a target attribute and in
// __builtin_cpu_supports; elsewhere only the baseline copy exists
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && (__GNUC__ >= 12)
#define WETGRAN_HAVE_X86_64_V3 1
#define WETGRAN_TARGET_X86_64_V3 __attribute__((target("arch=x86-64-v3")))
#else
#define WETGRAN_HAVE_X86_64_V3 0
#define WETGRAN_TARGET_X86_64_V3
#endif

// a loop body written once and compiled into each copy
#define WETGRAN_ALWAYS_INLINE inline __attribute__((always_inline))

namespace Wetgran {

// max(x, 0) with std::max's result for every x (NaN included), as one
// instruction (maxsd): GCC compiles std::max(x, 0.0) in the pair loop into
// a branch with a separate path for 0, a branch on the overlap that a
// sheared packing, with stretched bridges among its overlaps, mispredicts
inline double positive_part(double x)
{
#if defined(__SSE2__)
  // maxsd(a, b) is a > b ? a : b, so this is 0 > x ? 0 : x = std::max(x, 0.0)
  return _mm_cvtsd_f64(_mm_max_sd(_mm_setzero_pd(), _mm_set_sd(x)));
#else
  return std::max(x, 0.0);
#endif
}

enum class Isa { BASELINE, X86_64_V3 };

inline const char *isa_name(Isa isa)
{
  return isa == Isa::X86_64_V3 ? "x86-64-v3" : "baseline";
}

inline bool cpu_has_x86_64_v3()
{
#if WETGRAN_HAVE_X86_64_V3
  return __builtin_cpu_supports("x86-64-v3");
#else
  return false;
#endif
}

// the copy to run: WETGRAN_KERNEL if set, else the best the CPU has.
// Returns an empty message on success, else why the setting is refused.
inline std::string select_isa(Isa &isa)
{
  const char *env = std::getenv("WETGRAN_KERNEL");
  const bool v3 = cpu_has_x86_64_v3();
  if (!env || !*env || std::strcmp(env, "auto") == 0) {
    isa = v3 ? Isa::X86_64_V3 : Isa::BASELINE;
    return {};
  }
  if (std::strcmp(env, "baseline") == 0) {
    isa = Isa::BASELINE;
    return {};
  }
  if (std::strcmp(env, "x86-64-v3") == 0) {
    if (v3) {
      isa = Isa::X86_64_V3;
      return {};
    }
    return "WETGRAN_KERNEL = x86-64-v3, but this CPU or build has no x86-64-v3 copy "
           "(it needs AVX2, BMI2 and FMA, and a build with GCC 12 or newer); "
           "unset WETGRAN_KERNEL or set it to auto or baseline";
  }
  return std::string("WETGRAN_KERNEL = '") + env +
      "' is not a kernel; allowed: auto, baseline, x86-64-v3 (or unset it)";
}

}    // namespace Wetgran

#endif
