// The wire codec on arbitrary bytes: decode must refuse or accept without a crash, a leak or
// undefined behaviour, and whatever it accepts must encode and decode to the same message type.
#include <cstdint>
#include <cstdlib>
#include <span>

#include "protocol/codec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace fusion::protocol;
  const auto message = decode(std::span<const uint8_t>(data, size));
  if (!message.ok()) return 0;
  const std::vector<uint8_t> again = encode(message.value());
  const auto back = decode(again);
  if (!back.ok() || back.value().index() != message.value().index()) std::abort();
  return 0;
}
