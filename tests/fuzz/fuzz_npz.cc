// The .npz reader (libzip, then each member's .npy header and data) on arbitrary bytes, through
// a file as users give it: read must refuse or accept without a crash, a leak or undefined
// behaviour.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>

#include "core/npz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // In memory where the machine has it: the file is rewritten on every execution.
  static const std::string path =
      std::string(::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp") + "/fusion_fuzz_npz_" +
      std::to_string(::getpid()) + ".npz";
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  const auto archive = fusion::NpzArchive::read(path);
  if (archive.ok())
    for (const auto& [name, array] : archive.value().arrays()) {
      (void)array.to_double();
      (void)array.to_string();
    }
  // The .npy parser on its own, too: the bytes as one member's image.
  (void)fusion::parse_npy(std::span<const uint8_t>(data, size), "fuzz.npy");
  return 0;
}
