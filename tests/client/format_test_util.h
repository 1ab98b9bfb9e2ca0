// Helpers for the file-format tests: where the real recordings are, unique
// temporary paths, and byte patching of C3D files.
#ifndef MEND_TESTS_CLIENT_FORMAT_TEST_UTIL_H_
#define MEND_TESTS_CLIENT_FORMAT_TEST_UTIL_H_

#include <unistd.h>

#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <span>
#include <string>

#include <gtest/gtest.h>

namespace mend::client::testing {

inline std::string SharedData(const std::string& file) {
  return std::string(MEND_SOURCE_DIR) + "/../shared/data/" + file;
}
inline std::string Bundled85_02() { return std::string(MEND_SOURCE_DIR) + "/data/85_02.c3d"; }

// A path in the test temp directory unique to this test and process.
inline std::string TempPath(const std::string& file) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string dir = ::testing::TempDir() + "mend_formats_" + std::to_string(::getpid()) + "_" +
                    (info ? std::string(info->test_suite_name()) + "." + info->name() : "x");
  std::filesystem::create_directories(dir);
  return dir + "/" + file;
}

inline std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}
inline void WriteAll(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

inline std::span<const uint8_t> AsBytes(const std::string& s) {
  return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
}

inline uint16_t GetU16(const std::string& b, size_t at) {
  return static_cast<uint16_t>(static_cast<uint8_t>(b[at]) | (static_cast<uint8_t>(b[at + 1]) << 8));
}
inline void PutU16(std::string* b, size_t at, uint16_t v) {
  (*b)[at] = static_cast<char>(v & 0xFF);
  (*b)[at + 1] = static_cast<char>(v >> 8);
}
inline float GetF32(const std::string& b, size_t at) {
  uint32_t u = 0;
  for (int i = 0; i < 4; ++i) u |= uint32_t(static_cast<uint8_t>(b[at + i])) << (8 * i);
  return std::bit_cast<float>(u);
}
inline void PutF32(std::string* b, size_t at, float f) {
  const uint32_t u = std::bit_cast<uint32_t>(f);
  for (int i = 0; i < 4; ++i) (*b)[at + i] = static_cast<char>((u >> (8 * i)) & 0xFF);
}

}  // namespace mend::client::testing

#endif  // MEND_TESTS_CLIENT_FORMAT_TEST_UTIL_H_
