// NumPy .npy arrays and .npz archives (a zip of .npy members, stored or deflated), read and
// written. Used for SMPL-X model files, AMASS-style motion files, normalisation statistics and
// anything else that should open in NumPy.
//
// Arrays are held in C order, little-endian. Fortran-order files are reordered on load. Arrays
// whose dtype is not numeric (Python objects, strings other than fixed-width unicode) are kept as
// raw bytes and reported as unsupported only when a caller asks for their values.
// Thread-compatible value types; the functions are thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace fusion {

enum class DType {
  kFloat32,
  kFloat64,
  kInt8,
  kInt16,
  kInt32,
  kInt64,
  kUInt8,
  kUInt16,
  kUInt32,
  kUInt64,
  kBool,
  kUnicode,      // fixed-width UTF-32 text ('<U<n>'), e.g. AMASS's 'gender'
  kUnsupported,  // anything else ('|O' pickled objects, big-endian, ...): kept as raw bytes
};

// The numpy name, e.g. "<f4"; for kUnsupported the descr found in the file.
std::string_view dtype_name(DType dtype);
bool dtype_is_numeric(DType dtype);

struct NpyArray {
  DType dtype = DType::kFloat64;
  std::string descr;           // numpy descr as read or to be written, e.g. "<f8", "<U6"
  std::vector<int64_t> shape;  // empty for a scalar
  std::vector<uint8_t> bytes;  // C order, numel() * item_size() bytes

  int64_t numel() const;
  size_t item_size() const;
  // "(10475, 3)"
  std::string shape_string() const;

  // Values converted to float, double or int64 from any numeric dtype (bool -> 0/1).
  // Fails with kUnsupported, naming the dtype, for non-numeric arrays.
  Result<std::vector<float>> to_float() const;
  Result<std::vector<double>> to_double() const;
  Result<std::vector<int64_t>> to_int64() const;
  // The text of a scalar or 1-element unicode array.
  Result<std::string> to_string() const;

  static NpyArray from_float(std::vector<int64_t> shape, std::span<const float> values);
  static NpyArray from_double(std::vector<int64_t> shape, std::span<const double> values);
  static NpyArray from_int64(std::vector<int64_t> shape, std::span<const int64_t> values);
  static NpyArray from_int32(std::vector<int64_t> shape, std::span<const int32_t> values);
  static NpyArray from_string(std::string_view text);
};

// Parses one .npy file image. `what` names it in errors ("a.npz: array 'f'").
Result<NpyArray> parse_npy(std::span<const uint8_t> image, std::string_view what);
// Serialises one array as a version 1.0 .npy image.
std::vector<uint8_t> serialize_npy(const NpyArray& array);

// The arrays of one .npz file by name (without the ".npy" suffix).
class NpzArchive {
 public:
  // Reads every member. Errors name the file and, where one is at fault, the member.
  static Result<NpzArchive> read(const std::string& path);

  // Writes all arrays; deflate-compressed unless `compress` is false (np.savez vs
  // savez_compressed).
  Status write(const std::string& path, bool compress = true) const;

  bool contains(std::string_view name) const;
  // The array, or kNotFound naming the file and the array.
  Result<const NpyArray*> get(std::string_view name) const;
  // The array after checking its rank and, for each dimension given as >= 0, its size; -1 matches
  // any size. Errors say what was expected: "m.npz: array 'weights' has shape (4, 3), expected
  // (V, 55) with V = 4".
  Result<const NpyArray*> get(std::string_view name, std::span<const int64_t> expected_shape,
                              std::string_view expected_text) const;

  void set(std::string name, NpyArray array) { arrays_[std::move(name)] = std::move(array); }
  void erase(std::string_view name);
  const std::map<std::string, NpyArray, std::less<>>& arrays() const { return arrays_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::map<std::string, NpyArray, std::less<>> arrays_;
};

}  // namespace fusion
