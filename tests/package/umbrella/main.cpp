// SPDX-License-Identifier: MIT
// The umbrella headers' translation units compiled and linked together (one per header).
#include <cstdio>

int main() {
  std::printf("umbrella headers ok: %s\n", PLARE_UMBRELLAS);
  return 0;
}
