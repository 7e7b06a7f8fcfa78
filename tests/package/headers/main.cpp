// SPDX-License-Identifier: MIT
// One translation unit per header, each compiled against its component's target alone (and its
// partners'), linked together.
#include <cstdio>

int main() {
  std::printf("headers ok: %s\n", PLARE_HEADERS);
  return 0;
}
