// Arrays of fixed-size Eigen values with every element set. `std::array<Eigen::Vector3f, N> a{}`
// does not zero them: an Eigen value's default constructor leaves it uninitialised, and the
// braces call it. Members that a reader may see before anything writes them use these.
#pragma once

#include <array>
#include <cstddef>

namespace fusion {

template <typename T, std::size_t N>
std::array<T, N> zeros() {
  std::array<T, N> a;
  a.fill(T::Zero());
  return a;
}

template <typename T, std::size_t N>
std::array<T, N> identities() {
  std::array<T, N> a;
  a.fill(T::Identity());
  return a;
}

}  // namespace fusion
