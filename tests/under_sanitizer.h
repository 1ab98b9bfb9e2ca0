// Whether this test binary is built with AddressSanitizer (scripts/test.sh's
// second build): tests whose figures the sanitizer's shadow memory, quarantine
// or slowdown would distort skip or scale down with it.
#ifndef MEND_TESTS_UNDER_SANITIZER_H_
#define MEND_TESTS_UNDER_SANITIZER_H_

namespace mend::testing {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kUnderSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kUnderSanitizer = true;
#else
inline constexpr bool kUnderSanitizer = false;
#endif
#else
inline constexpr bool kUnderSanitizer = false;
#endif

}  // namespace mend::testing

#endif  // MEND_TESTS_UNDER_SANITIZER_H_
