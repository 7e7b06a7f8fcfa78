// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <cstdlib>
#include <fstream>
#include <plare/io/npy.hpp>

#include "io_test_util.hpp"

namespace fs = std::filesystem;

TEST_CASE("npy header bytes are numpy's format 1.0, 64-byte aligned") {
  plare_test::temp_dir d("npyhdr");
  std::vector<float> v = {1, 2, 3, 4, 5, 6};
  plare::io::write_npy(d.path / "a.npy", std::span<const float>(v), {2, 3});
  std::ifstream in(d.path / "a.npy", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  REQUIRE(bytes.size() >= 10);
  CHECK(bytes.substr(0, 6) == "\x93NUMPY");
  CHECK(bytes[6] == 1);
  CHECK(bytes[7] == 0);
  const std::size_t hlen =
      static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
  CHECK((10 + hlen) % 64 == 0);
  const std::string header = bytes.substr(10, hlen);
  CHECK(header.find("'descr': '<f4'") != std::string::npos);
  CHECK(header.find("'fortran_order': False") != std::string::npos);
  CHECK(header.find("'shape': (2, 3)") != std::string::npos);
  CHECK(header.back() == '\n');
  CHECK(bytes.size() == 10 + hlen + 6 * 4);
}

TEST_CASE("npy round trip, with f4 -> f8 conversion") {
  plare_test::temp_dir d("npyrt");
  std::vector<float> v = {1.5f, -2.0f, 3.25f};
  plare::io::write_npy(d.path / "v.npy", std::span<const float>(v), {3});
  auto back = plare::io::read_npy<double>(d.path / "v.npy", "v", {3});
  CHECK(back.data == std::vector<double>{1.5, -2.0, 3.25});
}

TEST_CASE("npy errors name the file and the field") {
  plare_test::temp_dir d("npyerr");
  std::vector<double> v(12, 1.0);
  const auto f = d.path / "obs.npy";
  plare::io::write_npy(f, std::span<const double>(v), {4, 3});
  CHECK_THROWS_WITH_AS(
      plare::io::read_npy<double>(f, "observations", {4, 5}),
      doctest::Contains("field 'observations': dimension mismatch: shape (4, 3), expected (4, 5)"),
      plare::format_error);
  CHECK_THROWS_WITH_AS(plare::io::read_npy<std::int64_t>(f, "labels"),
                       doctest::Contains("cannot be read as integer"), plare::format_error);
  CHECK_THROWS_WITH_AS(plare::io::read_npy<double>(d.path / "nope.npy", "actions"),
                       doctest::Contains("nope.npy: field 'actions': file is missing"),
                       plare::format_error);
  fs::resize_file(f, fs::file_size(f) - 5);
  try {
    (void)plare::io::read_npy<double>(f, "observations");
    FAIL("no error for a truncated file");
  } catch (const plare::format_error& e) {
    CHECK(e.file() == f.string());
    CHECK(e.field() == "observations");
    CHECK(std::string(e.what()).find(
              "truncated: the header promises 96 data bytes for shape (4, 3), the file has 91") !=
          std::string::npos);
  }
  std::ofstream(d.path / "junk.npy") << "hello";
  CHECK_THROWS_WITH_AS(plare::io::read_npy<double>(d.path / "junk.npy", "x"),
                       doctest::Contains("bad magic"), plare::format_error);
}

TEST_CASE("numpy reads our arrays and we read numpy's") {
  const std::string py = plare_test::numpy_python();
  if (py.empty()) {
    MESSAGE("python3-numpy not found: skipped (header bytes are checked above)");
    return;
  }
  plare_test::temp_dir d("numpy");
  std::vector<float> v = {0.5f, 1.5f, 2.5f, 3.5f, 4.5f, 5.5f};
  plare::io::write_npy(d.path / "ours.npy", std::span<const float>(v), {3, 2});
  const std::string script =
      "import numpy as np, sys; a = np.load(sys.argv[1] + '/ours.npy'); "
      "assert a.dtype == np.float32 and a.shape == (3, 2) and a[2, 1] == 5.5 and a[1, 0] == 2.5, "
      "(a.dtype, a); "
      "np.save(sys.argv[1] + '/theirs.npy', np.arange(10, dtype=np.int64).reshape(2, 5)); "
      "np.save(sys.argv[1] + '/theirs_f.npy', np.linspace(0, 1, 5).astype(np.float32))";
  const std::string cmd = py + " -c \"" + script + "\" " + d.path.string();
  REQUIRE(std::system(cmd.c_str()) == 0);
  auto t = plare::io::read_npy<std::int64_t>(d.path / "theirs.npy", "t", {2, 5});
  CHECK(t.data[7] == 7);
  auto tf = plare::io::read_npy<double>(d.path / "theirs_f.npy", "tf", {5});
  CHECK(tf.data[2] == doctest::Approx(0.5));
}

TEST_CASE("empty arrays round-trip") {
  plare_test::temp_dir d("npyempty");
  std::vector<double> none;
  plare::io::write_npy(d.path / "e.npy", std::span<const double>(none), {0});
  auto back = plare::io::read_npy<double>(d.path / "e.npy", "e", {0});
  CHECK(back.data.empty());
  CHECK(back.shape == std::vector<std::int64_t>{0});
  std::vector<float> none2;
  plare::io::write_npy(d.path / "e2.npy", std::span<const float>(none2), {0, 35});
  CHECK(plare::io::read_npy<double>(d.path / "e2.npy", "e2", {0, 35}).data.empty());
}

namespace {
/// An npy file of format `major`.0 whose header dict is `dict` and whose length field says
/// `claimed` bytes (the real length when 0), followed by `data`.
std::string npy_bytes(int major, const std::string& dict, std::uint32_t claimed = 0,
                      const std::string& data = {}) {
  std::string out = "\x93NUMPY";
  out += static_cast<char>(major);
  out += '\0';
  const std::uint32_t len = claimed ? claimed : static_cast<std::uint32_t>(dict.size());
  for (int i = 0; i < (major == 1 ? 2 : 4); ++i) out += static_cast<char>((len >> (8 * i)) & 0xff);
  return out + dict + data;
}
std::string read_error(const fs::path& p, const std::string& bytes) {
  { std::ofstream(p, std::ios::binary) << bytes; }
  try {
    (void)plare::io::read_npy<double>(p, "observations");
  } catch (const plare::data_error& e) {
    CHECK(e.file() == p.string());
    CHECK(e.field() == "observations");
    return e.reason();
  }
  return "no error";
}
}  // namespace

// issue 22: inputs the npy fuzzer (tests/fuzz/fuzz_npy.cpp) found; each was a crash before
TEST_CASE("fuzz regressions: npy headers that promised gigabytes or overflowed are data errors") {
  plare_test::temp_dir d("npyfuzz");
  const auto f = d.path / "bad.npy";
  const std::string dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }\n";
  // OOM: a version-3 length field of 0x88000074 allocated 2.2 GB before reading a byte
  CHECK(read_error(f, npy_bytes(3, dict, 0x88000074u)) ==
        "npy header length 2281701492 is implausible (over 1048576 bytes)");
  // a length within the cap but past the end of the file is a truncated header
  CHECK(read_error(f, npy_bytes(2, dict, 5000)) == "truncated npy header");
  // std::out_of_range from std::stoll (not a plare error) on a 25-digit dimension
  CHECK(
      read_error(f, npy_bytes(1,
                              "{'descr': '<f8', 'fortran_order': False, 'shape': "
                              "(1234567890123456789012345,), }\n")) ==
      "implausible dimension 1234567890123456789012345 in npy shape '1234567890123456789012345,'");
  // signed overflow (UBSan) of the element count: three dimensions of 2^40
  CHECK(read_error(f, npy_bytes(1,
                                "{'descr': '<f8', 'fortran_order': False, 'shape': "
                                "(1099511627776, 1099511627776, 1099511627776), }\n")) ==
        "implausible npy shape (1099511627776, 1099511627776, 1099511627776): its data would not "
        "fit in 2^62 bytes");
  // the largest plausible dimension is still read as a (truncated) array
  CHECK(read_error(f, npy_bytes(1,
                                "{'descr': '<f8', 'fortran_order': False, 'shape': "
                                "(1099511627776,), }\n")) ==
        "truncated: the header promises 8796093022208 data bytes for shape (1099511627776,), the "
        "file has 0");
}
