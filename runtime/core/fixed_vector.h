// A vector with its capacity fixed at compile time and its elements inline: what the answer path
// uses where a count varies per frame (the tracked points given, the joints of a pose), so that
// answering a frame allocates nothing. Pushing past N is a programming error (asserted).
// Value semantics; thread-compatible.
#pragma once

#include <array>
#include <cassert>
#include <cstddef>
#include <iterator>

namespace fusion {

template <typename T, size_t N>
class FixedVector {
 public:
  FixedVector() = default;
  template <std::input_iterator It>
  FixedVector(It first, It last) {
    assign(first, last);
  }

  static constexpr size_t capacity() { return N; }
  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }

  void clear() { size_ = 0; }
  void push_back(const T& value) {
    assert(size_ < N);
    items_[size_++] = value;
  }
  void assign(size_t count, const T& value) {
    assert(count <= N);
    for (size_ = 0; size_ < count; ++size_) items_[size_] = value;
  }
  template <std::input_iterator It>
  void assign(It first, It last) {
    assert(static_cast<size_t>(std::distance(first, last)) <= N);
    size_ = 0;
    for (; first != last; ++first) items_[size_++] = *first;
  }

  T& operator[](size_t i) { return items_[i]; }
  const T& operator[](size_t i) const { return items_[i]; }
  T& back() { return items_[size_ - 1]; }
  const T& back() const { return items_[size_ - 1]; }
  T* begin() { return items_.data(); }
  T* end() { return items_.data() + size_; }
  const T* begin() const { return items_.data(); }
  const T* end() const { return items_.data() + size_; }

  friend bool operator==(const FixedVector& a, const FixedVector& b) {
    if (a.size_ != b.size_) return false;
    for (size_t i = 0; i < a.size_; ++i)
      if (!(a.items_[i] == b.items_[i])) return false;
    return true;
  }

 private:
  std::array<T, N> items_{};
  size_t size_ = 0;
};

}  // namespace fusion
